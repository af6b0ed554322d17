"""Tracker speed: frames per second for 5 views at 640x480 (image loading excluded, edge maps included), median
over the sequence, for batch sizes B, with a profile of where the time goes.

    python -m experiments.bench_tracker [--frames 30] [--batch 1 4] [--device cpu] [--profile]

Renders a walking sequence once (ring5), then tracks B copies of it in one batch starting from the true pose.
Frames per second count sequence frames: B items of one frame each count B.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import statistics

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from suittrack.track import Tracker
from synth.motion import walk
from synth.render import SuitRenderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    model = build_humanoid()
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40.0)
    poses = walk(model, args.frames, 30.0)
    renderer = SuitRenderer(model, cams)
    frames = torch.from_numpy(np.stack([np.stack(renderer.render(p, frame_index=t)[0]) for t, p in enumerate(poses)]))
    renderer.close()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, threads {torch.get_num_threads()}, device {args.device}")
    for B in args.batch:
        trk = Tracker(model, cams, {})
        state = trk.init_state(torch.as_tensor(poses[0], dtype=torch.float32, device=args.device)[None].repeat(B, 1))
        prof = cProfile.Profile() if args.profile else None
        seconds = []
        for t in range(args.frames):
            images = frames[t].to(args.device)[None].expand(B, -1, -1, -1).contiguous()
            if prof is not None and t > 0:
                prof.enable()
            out = trk.step(state, images)
            if prof is not None:
                prof.disable()
            seconds.append(out.seconds)
        med = statistics.median(seconds[1:])
        err = np.linalg.norm(model.skeleton.point_positions(state.pose.double().cpu())[0].numpy()
                             - model.skeleton.point_positions(torch.as_tensor(poses[-1]))[None].numpy()[0], axis=-1).mean() * 1000
        print(f"B={B}: median {med * 1000:.0f} ms per batch step -> {B / med:.2f} frames/s "
              f"({1 / med:.2f} steps/s); last-frame MPJPE of item 0: {err:.1f} mm")
        if prof is not None:
            s = io.StringIO()
            pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(25)
            print(s.getvalue())


if __name__ == "__main__":
    main()
