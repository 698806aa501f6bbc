"""Rollout videos: both policy cameras side by side, upscaled, over a text panel with score and concepts.

The frames are what the policy saw (its cameras at its image size), upscaled by an integer factor with
nearest-neighbour so pixels stay honest and the text stays readable. The panel shows the running score and
the policy's latest concept predictions (argmax and probability; green when it matches the configuration,
red otherwise — the truth is only drawn, never given to the policy). One H.264 (libx264, yuv420p) mp4 per
episode, written to a temporary file in the target folder and renamed when complete.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from conceptact.atomic import temp_file_beside
from conceptact.constants import image_key

FONT_SIZE = 14
LINE_HEIGHT = 18
PAD = 6
WHITE, GREY, GREEN, RED = (240, 240, 240), (170, 170, 170), (90, 220, 90), (240, 90, 90)
CRF = "23"  # visually clean for flat simulated scenes at a fraction of the size of LeRobot's GOP-2 setting


class EpisodeVideo:
    """Accumulates one episode's frames into ``path`` (an mp4); ``close()`` finishes and renames it.

    ``concept_names`` fixes the panel layout up front (a video's frame size cannot change midway).
    """

    def __init__(
        self,
        path: str | Path,
        fps: int,
        cameras: Sequence[str],
        image_size: tuple[int, int],
        concept_names: Sequence[str] = (),
        scale: int = 3,
        title: str = "",
    ):
        self.path = Path(path)
        self.fps = int(fps)
        self.cameras = tuple(cameras)
        self.scale = int(scale)
        self.title = title
        self.concept_names = tuple(concept_names)
        self.font = ImageFont.load_default(size=FONT_SIZE)
        h, w = image_size
        self.width = _even(w * len(self.cameras) * self.scale)
        self._image_h = h * self.scale
        self._cols, self._col_w = self._grid()
        rows = math.ceil(len(self.concept_names) / self._cols) if self.concept_names else 0
        self.height = _even(self._image_h + 2 * PAD + LINE_HEIGHT * (1 + rows))
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = temp_file_beside(self.path)
        os.close(fd)
        self._tmp = Path(tmp)
        self._container = av.open(tmp, "w", format="mp4")
        self._stream = self._container.add_stream("libx264", rate=self.fps, options={"crf": CRF})
        self._stream.width, self._stream.height, self._stream.pix_fmt = self.width, self.height, "yuv420p"

    def _grid(self) -> tuple[int, int]:
        """(columns, column width) for the concept entries, sized for the widest possible entry."""
        if not self.concept_names:
            return 1, self.width
        widest = max(self.font.getlength(f"{n}: rectangle 1.00") for n in self.concept_names) + 2 * PAD
        cols = max(1, int(self.width // widest))
        return cols, self.width // cols

    def add(
        self,
        observation: Mapping[str, np.ndarray],
        step: int,
        score: int,
        max_score: int,
        concepts: Mapping[str, tuple[str, float, str | None]] | None = None,
    ) -> None:
        """One frame: ``concepts`` maps class → (predicted value, probability, true value or None)."""
        frame = av.VideoFrame.from_ndarray(
            self._compose(observation, step, score, max_score, concepts or {}), format="rgb24"
        )
        frame.pts, frame.time_base = self.frames, Fraction(1, self.fps)
        self._mux(self._stream.encode(frame))
        self.frames += 1

    def _compose(self, observation, step, score, max_score, concepts) -> np.ndarray:
        images = [np.asarray(observation[image_key(c)]) for c in self.cameras]  # each (h, w, 3) uint8
        row = np.concatenate(images, axis=1)  # (h, n·w, 3)
        row = np.repeat(np.repeat(row, self.scale, axis=0), self.scale, axis=1)  # (h·s, n·w·s, 3)
        canvas = np.zeros((self.height, self.width, 3), dtype=np.uint8)  # (H, W, 3), black panel
        canvas[: row.shape[0], : min(row.shape[1], self.width)] = row[:, : self.width]
        img = Image.fromarray(canvas)
        draw = ImageDraw.Draw(img)
        for i, cam in enumerate(self.cameras):
            x = i * self.width // len(self.cameras)
            draw.text((x + PAD, PAD), cam, fill=WHITE, font=self.font, stroke_width=2, stroke_fill=(0, 0, 0))
        y = self._image_h + PAD
        colour = GREEN if score == max_score else WHITE
        draw.text((PAD, y), f"{self.title}  step {step}  score {score}/{max_score}", fill=colour, font=self.font)
        for k, name in enumerate(self.concept_names):
            r, c = divmod(k, self._cols)
            xy = (PAD + c * self._col_w, y + LINE_HEIGHT * (1 + r))
            if name not in concepts:
                draw.text(xy, f"{name}: –", fill=GREY, font=self.font)
                continue
            value, prob, true = concepts[name]
            fill = GREY if true is None else (GREEN if value == true else RED)
            draw.text(xy, f"{name}: {value} {prob:.2f}", fill=fill, font=self.font)
        return np.asarray(img)

    def _mux(self, packets) -> None:
        for packet in packets:
            self._container.mux(packet)

    def close(self) -> Path:
        """Flush the encoder and move the finished file into place."""
        try:
            self._mux(self._stream.encode())
            self._container.close()
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        return self.path

    def abort(self) -> None:
        """Drop an unfinished video (an episode that raised): never leave a half-written file behind."""
        try:
            self._container.close()
        except Exception:  # noqa: BLE001 - the container may already be closed or broken
            pass
        self._tmp.unlink(missing_ok=True)


def _even(n: int) -> int:
    return n + n % 2  # yuv420p needs even frame sizes
