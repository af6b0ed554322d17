"""One timed tracking run for :mod:`experiments.bench_tracker`, in its own process so that another checkout of
the package (``PYTHONPATH``) can be timed the same way.

    python experiments/bench_worker.py FRAMES.npz B DEVICE THREADS [STAGES [KERNEL_THREADS [SETTINGS]]]

Reads ``frames (T, V, H, W)`` and ``poses (T, D)`` (the rig is the benchmark's ring5), tracks B copies from the
true pose of frame 0 and prints one JSON line: ``seconds`` per step, ``pose`` of item 0 per frame, ``stages`` (ms per
frame of each stage, with STAGES=1 and the new package only). Uses only the tracker's public API, which the old
``suittrack.tracker`` module shares (its step returned a dict). THREADS sets torch's threads and the tracker's
``threads`` option, KERNEL_THREADS its ``kernel_threads`` (0: all cores), where the package has them; SETTINGS is a
JSON object of further nested tracker options (``{"crosses": {"enabled": true}}``).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import sys
import time

import numpy as np
import torch


def _stage_timers() -> dict[str, float]:
    """Wrap the stages of :mod:`suittrack.track.tracker` (and of :mod:`suittrack.track.fine`, where they are looked
    up) with timers; returns the accumulator (seconds)."""
    import importlib

    import suittrack.track.tracker as T

    acc: dict[str, float] = collections.defaultdict(float)

    def wrap(owner, name: str, label: str) -> None:
        fn = getattr(owner, name)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            acc[label] += time.perf_counter() - t0
            return out

        setattr(owner, name, timed)

    try:
        modules = [T, importlib.import_module("suittrack.track.fine")]
    except ImportError:  # before the fine rounds had their own module
        modules = [T]
    labels = {"frame_maps": "edge_maps", "fine_rounds": "rounds", "site_responses": "responses"}
    for mod in modules:
        for name in ("coarse_search", "select_sites", "gauss_newton", "search_along_normals", "_responses",
                     "site_responses", "frame_crosses", "frame_maps", "fine_rounds", "verdict"):  # fmt: skip
            if hasattr(mod, name):
                wrap(mod, name, labels.get(name, name.lstrip("_")))
    for name in ("_edge_maps", "_predict", "_rounds", "_verdict"):
        if hasattr(T.Tracker, name):
            wrap(T.Tracker, name, name.lstrip("_"))
    return acc


def _options(tracker_class: type, threads: int, kernel_threads: int) -> dict:
    """The tracker's ``threads`` and ``kernel_threads`` options where its package has them (older ones lack some)."""
    config = getattr(sys.modules[tracker_class.__module__], "TrackerConfig", None)
    names = {f.name for f in dataclasses.fields(config)} if config is not None else set()
    wanted = {"threads": threads, "kernel_threads": kernel_threads}
    return {k: v for k, v in wanted.items() if k in names}


def main() -> None:
    path, B, device, threads = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    stages = len(sys.argv) > 5 and sys.argv[5] == "1"
    kernel_threads = int(sys.argv[6]) if len(sys.argv) > 6 else 0
    settings = json.loads(sys.argv[7]) if len(sys.argv) > 7 else {}
    torch.set_num_threads(threads)
    from suittrack.body.humanoid import build_humanoid
    from suittrack.geometry.camera import Cameras

    try:
        from suittrack.track import Tracker
    except ImportError:  # the package before the track/ split
        from suittrack.tracker import Tracker  # type: ignore[no-redef]

        stages = False
    acc = _stage_timers() if stages else {}
    data = np.load(path)
    frames, poses = torch.from_numpy(data["frames"]), data["poses"]
    model = build_humanoid()
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40.0)
    trk = Tracker(model, cams, {**_options(Tracker, threads, kernel_threads), **settings})
    state = trk.init_state(torch.as_tensor(poses[0], dtype=torch.float32, device=device)[None].repeat(B, 1))
    seconds, track = [], []
    for t in range(len(frames)):
        images = frames[t].to(device)[None].expand(B, -1, -1, -1).contiguous()
        if t == 1:
            acc.clear()
        if device == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        trk.step(state, images)
        if device == "cuda":
            torch.cuda.synchronize()
        seconds.append(time.perf_counter() - t0)
        track.append(state.pose[0].double().cpu().tolist())
    steps = max(1, len(frames) - 1)
    print(
        json.dumps(
            {
                "seconds": seconds,
                "pose": track,
                "stages": {k: v / steps * 1000 for k, v in sorted(acc.items(), key=lambda kv: -kv[1])},
            }
        )
    )


if __name__ == "__main__":
    main()
