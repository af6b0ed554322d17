"""Tracker speed: frames per second for 5 views at 640x480 (image loading excluded, edge maps included), for batch
sizes B, optionally against another revision of the package in the same run, with a per-stage profile.

    python -m experiments.bench_tracker [--frames 30] [--batch 1 4 16] [--repeats 3] [--device cpu]
                                        [--threads 1] [--kernel-threads 0] [--compare REV] [--stages]
                                        [--set KEY=VALUE ...] [--also KEY=VALUE ...]

Renders a walking sequence once (ring5), then tracks B copies of it in one batch from the true pose, each run in a
fresh process (:mod:`experiments.bench_worker`). ``--compare REV`` checks REV out into a temporary git worktree and
times it the same way, alternating with the working tree's code run by run. Frames per second count sequence
frames (B items of one frame each count B): B over the median step time of a run, then the median over the runs.
Each line also gives item 0's MPJPE against the ground truth over the sequence, and with ``--compare`` the largest
joint difference between the two revisions' tracks. ``--set crosses.enabled=true`` sets tracker options (nested keys
of ``tracker.``, values read as YAML) for the working tree's runs; ``--also KEY=VALUE ...`` times the working tree a
second time with those options on top, alternating run by run (``--also crosses.enabled=true``: crosses off against
on, on the same machine at the same time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras

ROOT = Path(__file__).resolve().parent.parent
WORKER = Path(__file__).resolve().with_name("bench_worker.py")


def render(frames: int, path: Path) -> np.ndarray:
    """Render the benchmark's walk into ``path`` (``frames``, ``poses``); returns the true joints ``(T, J, 3)``."""
    from synth.motion import walk
    from synth.render import SuitRenderer

    model = build_humanoid()
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40.0)
    poses = walk(model, frames, 30.0)
    renderer = SuitRenderer(model, cams)
    images = np.stack([np.stack(renderer.render(p, frame_index=t)[0]) for t, p in enumerate(poses)])
    renderer.close()
    np.savez(path, frames=images, poses=poses)
    return model.skeleton.point_positions(torch.as_tensor(poses)).numpy()


def options(pairs: list[str]) -> dict:
    """Nested tracker options from ``KEY=VALUE`` pairs (``crosses.enabled=true`` -> ``{"crosses": {"enabled":
    True}}``), values read as YAML."""
    import yaml

    out: dict = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"error: --set/--also: expected KEY=VALUE, got {pair!r}")
        *path, name = key.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[name] = yaml.safe_load(value)
    return out


def run_worker(
    code: Path,
    data: Path,
    B: int,
    device: str,
    threads: int,
    stages: bool,
    kernel_threads: int = 0,
    settings: dict | None = None,
) -> dict:
    """One timed run of the package at ``code`` (a checkout's root) in a fresh process, with tracker ``settings``."""
    env = {**os.environ, "PYTHONPATH": str(code)}
    out = subprocess.run(
        [
            sys.executable,
            str(WORKER),
            str(data),
            str(B),
            device,
            str(threads),
            "1" if stages else "0",
            str(kernel_threads),
            json.dumps(settings or {}),
        ],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if out.returncode != 0:
        raise SystemExit(f"error: benchmark worker for {code} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def summary(runs: list[dict], B: int, truth: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """Median frames/s over the runs, its min and max, and item 0's joints ``(T, J, 3)`` of the last run."""
    fps = [B / statistics.median(r["seconds"][1:]) for r in runs]
    joints = build_humanoid().skeleton.point_positions(torch.as_tensor(runs[-1]["pose"])).numpy()
    return statistics.median(fps), min(fps), max(fps), joints


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1, help="torch's and OpenCV's threads (tracker.threads)")
    ap.add_argument("--kernel-threads", type=int, default=0, help="the compiled kernels' threads (0: all cores)")
    ap.add_argument("--compare", default=None, help="a git revision to time against the working tree")
    ap.add_argument("--stages", action="store_true", help="per-stage milliseconds per frame (working tree)")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="tracker options of the working tree")
    ap.add_argument(
        "--also", nargs="+", default=[], metavar="KEY=VALUE", help="time the working tree again with these on top"
    )
    args = ap.parse_args()
    settings = options(args.set)
    also = _merge(settings, options(args.also))
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, threads {args.threads}, "
        f"kernel threads {args.kernel_threads or 'all'}, "
        f"device {args.device}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "frames.npz"
        truth = render(args.frames, data)
        codes: dict[str, tuple[Path, dict]] = {"new": (ROOT, settings)}
        if args.compare:
            old = Path(tmp) / "old"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old), args.compare], check=True
            )
            codes = {f"old ({args.compare})": (old, {}), "new": (ROOT, settings)}
        if args.also:
            codes[f"new + {' '.join(args.also)}"] = (ROOT, also)
        try:
            for B in args.batch:
                runs: dict[str, list[dict]] = {k: [] for k in codes}
                for _ in range(args.repeats):  # alternate, so both see the same machine
                    for name, (code, opts) in codes.items():
                        runs[name].append(
                            run_worker(code, data, B, args.device, args.threads, False, args.kernel_threads, opts)
                        )
                tracks = {}
                for name in codes:
                    fps, lo, hi, tracks[name] = summary(runs[name], B, truth)
                    err = np.linalg.norm(tracks[name] - truth, axis=-1).mean() * 1000
                    print(
                        f"B={B:3d} {name:>22s}: {fps:7.2f} frames/s (runs {lo:.2f}-{hi:.2f}), "
                        f"{1000 * B / fps:7.1f} ms per batch step; item 0 MPJPE {err:.3f} mm"
                    )
                if args.compare:
                    a, b = tracks[f"old ({args.compare})"], tracks["new"]
                    print(
                        f"B={B:3d} largest joint difference old vs new: "
                        f"{np.linalg.norm(a - b, axis=-1).max() * 1000:.3f} mm"
                    )
                if args.stages:
                    st = run_worker(ROOT, data, B, args.device, args.threads, True, args.kernel_threads, settings)[
                        "stages"
                    ]
                    print(
                        f"B={B:3d} stages (ms per batch step, nested ones inside their callers): "
                        + ", ".join(f"{k} {v:.1f}" for k, v in st.items())
                    )
        finally:
            if args.compare:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)


def _merge(base: dict, extra: dict) -> dict:
    """``base`` with the nested ``extra`` on top."""
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out.get(key, {}), value) if isinstance(value, dict) else value
    return out


if __name__ == "__main__":
    main()
