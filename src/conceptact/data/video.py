"""MP4 encoding and sequential decoding with PyAV.

Encoding mirrors LeRobot's ``encode_video_frames``: SVT-AV1 (``libsvtav1``) by default, yuv420p,
GOP 2 and CRF 30, so LeRobot's random-access decoders stay fast on our files. Many episodes are
appended to one continuous stream (v3.0); frame ``n`` of a file has presentation time ``n / fps``,
and an episode is addressed by its ``[from_timestamp, to_timestamp)`` window.

Decoding is always sequential over a whole episode window (one seek, then forward): that is what the
frame cache in :mod:`conceptact.data.frame_cache` stores, so training never seeks per sample.
"""

from __future__ import annotations

import fractions
import os
from pathlib import Path

import av
import numpy as np

# codec option → (PyAV encoder, encoder options). LeRobot: g=2, crf=30, pix_fmt yuv420p.
ENCODERS: dict[str, tuple[str, dict[str, str]]] = {
    "av1": ("libsvtav1", {"g": "2", "crf": "30"}),
    "h264": ("libx264", {"g": "2", "crf": "30"}),
}
PIX_FMT = "yuv420p"
REALTIME = {getattr(os, name) for name in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, name)}


def _scheduling(tid: int) -> tuple[int, int] | None:
    """(policy, real-time priority) of one thread of this process; None where it is gone or unknown."""
    try:
        return os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority
    except (AttributeError, OSError):
        return None


def _demote_realtime_threads(policy: tuple[int, int]) -> None:
    """Put every thread of this process that runs at a real-time policy back on ``policy``.

    Run as root (a container, a CI runner), SVT-AV1 switches the thread that opens an encoder to
    SCHED_FIFO at priority 99, and the threads it starts inherit it: the whole process would then run
    ahead of everything else on the machine, ``nice`` included, to its end (a sweep that collected its
    dataset kept its workers there and left another process 5 % of the cores). Encoding speed does not
    need it: the frames come from the simulator at its pace.
    """
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        now = _scheduling(tid)
        if now is not None and now[0] in REALTIME and now != policy:
            try:
                os.sched_setscheduler(tid, policy[0], os.sched_param(policy[1]))
            except OSError:
                pass  # a thread that ended in between


class VideoError(ValueError):
    """A video file that cannot be opened or does not hold the frames its metadata promises."""


def _open_error(path: Path, err: Exception) -> VideoError:
    return VideoError(f"{path}: cannot read video (truncated or not an mp4?): {err}")


class VideoFileWriter:
    """One growing mp4 file for one camera; episodes are appended as contiguous frame runs."""

    def __init__(self, path: Path, fps: int, height: int, width: int, codec: str = "av1"):
        if codec not in ENCODERS:
            raise ValueError(f"video codec {codec!r} is not supported; expected one of {list(ENCODERS)}")
        encoder, options = ENCODERS[codec]
        try:
            av.codec.Codec(encoder, "w")
        except av.codec.codec.UnknownCodecError:
            raise ValueError(f"PyAV {av.__version__} has no {encoder!r} encoder for codec {codec!r}") from None
        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints a banner per stream otherwise
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = int(fps)
        self.height, self.width = int(height), int(width)
        # faststart puts the index (moov) first, as LeRobot's files do, so streamed reads can start early
        self._container = av.open(str(self.path), "w", options={"movflags": "faststart"})
        self._stream = self._container.add_stream(encoder, rate=self.fps, options=dict(options))
        self._stream.width, self._stream.height, self._stream.pix_fmt = self.width, self.height, PIX_FMT
        self._policy = _scheduling(0)  # what the encoder may change when it opens (see _encode)
        self.num_frames = 0
        self.size_bytes = 0  # bytes of packets muxed so far
        self._muxed_packets = 0

    def append(self, frames: np.ndarray) -> tuple[float, float]:
        """Encode ``(T, H, W, 3)`` uint8 frames; returns the episode's (from_timestamp, to_timestamp)."""
        if frames.ndim != 4 or frames.shape[1:] != (self.height, self.width, 3) or frames.dtype != np.uint8:
            raise ValueError(
                f"{self.path}: expected uint8 frames of shape (T, {self.height}, {self.width}, 3), "
                f"got {frames.dtype} {frames.shape}"
            )
        start = self.num_frames
        for img in frames:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            frame.pts = self.num_frames
            frame.time_base = fractions.Fraction(1, self.fps)
            self._encode(frame)
            self.num_frames += 1
        return start / self.fps, self.num_frames / self.fps

    def _encode(self, frame: av.VideoFrame | None) -> None:
        self._mux(self._stream.encode(frame))
        if self._policy is not None and _scheduling(0) != self._policy:
            _demote_realtime_threads(self._policy)

    def _mux(self, packets) -> None:
        for packet in packets:
            self.size_bytes += packet.size
            self._muxed_packets += 1
            self._container.mux(packet)

    @property
    def estimated_bytes(self) -> float:
        """File size once flushed.

        The encoder holds back a look-ahead of frames, so those are extrapolated from the bytes per
        muxed frame (or a 1:100 compression guess before the first packet).
        """
        pending = self.num_frames - self._muxed_packets
        per_frame = self.size_bytes / self._muxed_packets if self._muxed_packets else self.height * self.width * 0.03
        return self.size_bytes + pending * per_frame

    def close(self) -> None:
        if self._container is not None:
            self._encode(None)  # flush delayed frames
            self._container.close()
            self._container = None


def probe_video(path: Path) -> dict:
    """Stream facts without decoding: frame count, duration (s), size, codec, pix_fmt, fps."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: video file not found")
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise VideoError(f"{path}: has no video stream")
            st = container.streams.video[0]
            duration = float(st.duration * st.time_base) if st.duration else float(container.duration or 0) / 1e6
            return {
                "frames": int(st.frames),
                "duration": duration,
                "height": st.height,
                "width": st.width,
                "codec": st.codec_context.codec.canonical_name
                if hasattr(st.codec_context, "codec")
                else st.codec_context.name,
                "pix_fmt": st.pix_fmt,
                "fps": float(st.average_rate or st.base_rate or 0),
            }
    except av.error.FFmpegError as err:
        raise _open_error(path, err) from None


def lerobot_video_info(path: Path) -> dict:
    """The ``features[key]["info"]`` block LeRobot's ``get_video_info`` stores in info.json."""
    p = probe_video(path)
    return {
        "video.height": p["height"],
        "video.width": p["width"],
        "video.codec": p["codec"],
        "video.pix_fmt": p["pix_fmt"],
        "video.is_depth_map": False,
        "video.fps": int(round(p["fps"])),
        "video.channels": 3,
        "has_audio": False,
    }


def decode_window(path: Path, from_ts: float, num_frames: int, fps: float) -> np.ndarray:
    """Frames at ``from_ts + i / fps``, ``i < num_frames``, in one forward pass → ``(T, H, W, 3)`` uint8.

    Frames are matched to indices by presentation time (rounded to the nearest frame), like LeRobot's
    timestamp lookup, so a v2.1 file starting at 0 and a v3.0 file holding many episodes decode alike.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: video file not found")
    out: np.ndarray | None = None
    filled = np.zeros(num_frames, dtype=bool)
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            if from_ts > 0:
                container.seek(int(from_ts / stream.time_base), stream=stream, backward=True, any_frame=False)
            for frame in container.decode(stream):
                if frame.pts is None:
                    continue
                i = int(round((float(frame.pts * stream.time_base) - from_ts) * fps))
                if i < 0:
                    continue
                if i >= num_frames:
                    break
                if out is None:
                    out = np.empty((num_frames, frame.height, frame.width, 3), dtype=np.uint8)
                out[i] = frame.to_ndarray(format="rgb24")
                filled[i] = True
    except av.error.FFmpegError as err:
        raise _open_error(path, err) from None
    if out is None or not filled.all():
        got = int(filled.sum())
        raise VideoError(
            f"{path}: holds {got} frames in [{from_ts:.3f}s, {from_ts + num_frames / fps:.3f}s) "
            f"but the parquet data has {num_frames}; frame counts disagree"
        )
    return out


def write_png(path: Path, image: np.ndarray) -> Path:
    """Save one ``(H, W, 3)`` uint8 frame (the annotation prompt shows an episode's first frame).

    Pillow is always present (matplotlib depends on it); torchvision's PNG writer is deprecated.
    """
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(image)).save(path)
    return path
