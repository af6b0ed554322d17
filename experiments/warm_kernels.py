"""Compile the tracker's numba kernels into their on-disk cache once, so that the first tracking run (or test run) on
a machine does not pay for it: ``scripts/setup.sh`` (``make setup``) runs this.

    python -m experiments.warm_kernels

numba compiles each kernel on its first call for each argument type and keeps the machine code under
``~/.cache/suittrack/numba-<hash of suittrack/compiled>`` (:mod:`suittrack.compiled.backend`). This renders three frames
of paper_walk (the generator's defaults: walk, ring5, 640x480) into a temporary folder and tracks them in float32 and
float64, one item and a batch of two, with the default options and with binary edges, crosses and outlines on, each
with the kernels' default, serial and two-thread loops. Measured on 2 cores: ``tests/test_tracker.py`` takes
117 s with an empty cache, 42 s with a warm one. Prints the seconds it took.
"""

from __future__ import annotations

import itertools
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from suittrack.hydra_app import CONFIG_DIR
from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker
from synth.generate import generate

OPTIONS = ({}, {"edges": {"mode": "binary"}}, {"crosses": {"enabled": True}}, {"outlines": {"enabled": True}})
THREADS = ({}, {"kernel_threads": 1}, {"kernel_threads": 2})  # the serial and the parallel twins


def main() -> None:
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose(config_name="synth", overrides=["frames=3", f"out={Path(tmp) / 'walk'}", "progress=false"])
        seq = load_sequence(generate(cfg))
        images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]
        first = torch.as_tensor(seq.gt["pose"][:1])
        for dtype in (torch.float32, torch.float64):
            for options, threads, batch in itertools.product(OPTIONS, THREADS, (1, 2)):
                tracker = Tracker(seq.body, seq.cameras, {**options, **threads})
                tracker.track(images.expand(batch, -1, -1, -1, -1), first.expand(batch, -1).to(dtype))
    print(f"compiled the tracker's kernels in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
