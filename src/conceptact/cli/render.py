"""``conceptact render --task T --config ID --out FILE.png|FILE.mp4``: a picture or clip of a configuration.

A ``.png`` shows the scene after ``--step`` demonstrator steps (0: as the episode starts); an ``.mp4`` is a
whole scripted demonstration. ``--camera all`` puts the ``front`` view beside the two policy cameras.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from conceptact.cli.choices import TASKS

if TYPE_CHECKING:
    import numpy as np

CAMERA_CHOICES = ("front", "scene", "wrist", "all")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render", help="render a task configuration to .png or .mp4", description=__doc__.splitlines()[0]
    )
    p.add_argument("--task", choices=TASKS, required=True)
    p.add_argument("--config", required=True, help="configuration id (see `conceptact tasks show`)")
    p.add_argument("--out", type=Path, required=True, help="output .png or .mp4")
    p.add_argument("--rule", default=None, help="sorting rule variant: prose (default) or formula")
    p.add_argument("--camera", choices=CAMERA_CHOICES, default="all")
    p.add_argument("--size", type=int, nargs=2, default=(480, 640), metavar=("H", "W"))
    p.add_argument("--step", type=int, default=0, help="(.png) demonstrator steps to run first")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=run)


def _frame(env, camera: str, size: tuple[int, int]) -> np.ndarray:
    """One image (H, W, 3); for ``all`` the front view (H, W) above scene | wrist, each (H/2, W/2)."""
    import numpy as np

    if camera == "front":
        return env.render()
    if camera != "all":
        return _render(env, camera, size)
    h, w = size
    small = [_render(env, c, (h // 2, w // 2)) for c in ("scene", "wrist")]
    return np.concatenate([env.render(), np.concatenate(small, axis=1)], axis=0)  # (H + H/2, W, 3)


def _render(env, camera: str, size: tuple[int, int]) -> np.ndarray:
    """A policy camera at picture size (one renderer per size, kept on the env, shadows on for looks)."""
    from conceptact.sim.physics import Cameras

    cache = env.__dict__.setdefault("_picture_cameras", {})
    if size not in cache:
        cache[size] = Cameras(env.scene.model, *size, shadows=True, skybox=True)
    return cache[size].render(env.scene.data, camera)


def run(args) -> int:
    import numpy as np

    from conceptact.cli.main import CLIError
    from conceptact.sim.demonstrator import ScriptedDemonstrator
    from conceptact.sim.env import make_env

    suffix = args.out.suffix.lower()
    if suffix not in (".png", ".mp4"):
        raise CLIError(f"--out must end in .png or .mp4, got {args.out}")
    if args.out.exists() and not args.overwrite:
        raise FileExistsError(f"{args.out}: already exists; pass --overwrite to replace it")
    size = (int(args.size[0]), int(args.size[1]))
    env = make_env(args.task, rule=args.rule, cameras=(), terminate_on_success=False, render_size=size)
    env.reset(seed=args.seed, options={"config": env.task.configuration(args.config).id})
    demo = ScriptedDemonstrator(env, rng=np.random.default_rng(args.seed))
    demo.reset()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".png":
        for _ in range(max(0, args.step)):
            if demo.done:
                break
            env.step(demo.act())
        _write_png(args.out, _frame(env, args.camera, size))
    else:
        frames = [_frame(env, args.camera, size)]
        while True:
            action = demo.act()
            if demo.done:
                break
            env.step(action)
            frames.append(_frame(env, args.camera, size))
        _write_mp4(args.out, frames, fps=env.metadata["render_fps"])
    env.close()
    print(f"wrote {args.out} ({args.task} {args.config}, camera {args.camera})")
    return 0


def _write_png(path: Path, image: np.ndarray) -> None:
    import numpy as np
    from PIL import Image  # a matplotlib dependency

    Image.fromarray(np.ascontiguousarray(image)).save(path)


def _write_mp4(path: Path, frames: list[np.ndarray], fps: int) -> None:
    import av
    import numpy as np

    h, w = frames[0].shape[:2]
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = w - w % 2, h - h % 2, "yuv420p"
        for image in frames:
            even = np.ascontiguousarray(image[: h - h % 2, : w - w % 2])  # yuv420p needs even sizes
            frame = av.VideoFrame.from_ndarray(even, format="rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
