"""Generation speed: 640x480 views rendered per second (flat shading, ring5, walking), median of several runs.

    python -m experiments.bench_synth [--runs 5] [--frames 20] [--shading flat|lit]

Prints views/s for rendering alone (pyrender draw + read-back + grey conversion + compositing) and for
rendering plus PNG encoding and writing, as the dataset writer does; the OpenGL set-up (first frame) is excluded.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from synth.motion import walk
from synth.render import RenderConfig, SuitRenderer
from synth.writer import PngWriter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--shading", default="flat", choices=["flat", "lit"])
    args = ap.parse_args()

    model = build_humanoid()
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40.0)
    renderer = SuitRenderer(model, cams, RenderConfig(shading=args.shading))
    poses = walk(model, args.runs * args.frames, 30.0)
    renderer.render(poses[0])  # OpenGL set-up, textures upload
    render_only, with_write = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.runs):
            chunk = poses[r * args.frames : (r + 1) * args.frames]
            t0 = time.perf_counter()
            for p in chunk:
                renderer.render(p)
            render_only.append(len(chunk) * len(cams) / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            with PngWriter() as png:  # as the dataset writer does: encoding overlaps rendering
                for k, p in enumerate(chunk):
                    images, _ = renderer.render(p, frame_index=k)
                    for v, img in enumerate(images):
                        png.write(Path(tmp) / f"{v}_{k:06d}.png", img)
            with_write.append(len(chunk) * len(cams) / (time.perf_counter() - t0))
    renderer.close()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']}, shading={args.shading}"
    )
    print(f"runs: {args.runs} x {args.frames} frames x {len(cams)} views at 640x480")
    print(
        f"render only:        median {statistics.median(render_only):6.1f} views/s   (runs: "
        + ", ".join(f"{x:.1f}" for x in render_only)
        + ")"
    )
    print(
        f"render + PNG write: median {statistics.median(with_write):6.1f} views/s   (runs: "
        + ", ".join(f"{x:.1f}" for x in with_write)
        + ")"
    )


if __name__ == "__main__":
    main()
