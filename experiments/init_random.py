"""Automatic initialisation on random frames of DeepMimic clips at random headings (issue 5's must-show).

    python -m experiments.init_random [--samples 20] [--clips walk run jump punch] [--seed 0] [--out DIR]

For every sample: a clip, a heading, a frame and a place within 0.5 m of the rig's centre are drawn; that pose is
rendered in the 5-view ``ring5`` rig; :func:`suittrack.initialize.auto_init` runs on the frame alone, then one
tracker step on the same frame (the tracker's first-frame optimisation). A sample succeeds when the MPJPE after
that step is under ``--threshold`` mm. Writes ``results.json`` and ``table.md`` under ``--out``
(default ``experiments/results/init_random``) and prints the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from suittrack.initialize import InitConfig, auto_init
from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker, TrackerConfig
from synth.generate import generate

CONFIGS = Path(__file__).resolve().parents[1] / "suittrack" / "configs"


def sample(clip: str, heading: float, frame: int, shift: np.ndarray, out: Path, tracker: TrackerConfig) -> dict:
    """Render, initialise and track one sample; returns its record.

    The pose is frame ``frame`` of the clip at ``heading`` (degrees), its root moved horizontally to ``shift``
    (metres from the rig's centre) so that every view sees the body; it is rendered as a one-frame sequence.
    """
    from suittrack.body.humanoid import build_humanoid
    from synth.motion import deepmimic

    poses = deepmimic(build_humanoid(), frame + 1, 30.0, clip=clip, heading_deg=heading)
    pose = poses[frame].copy()
    pose[0:2] = shift
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "pose.npz", pose=pose[None], fps=30.0)
    with initialize_config_dir(str(CONFIGS), version_base=None):
        cfg = compose(
            "synth",
            overrides=[
                "motion=file",
                f"motion.path={out / 'pose.npz'}",
                "rig=ring5",
                "frames=1",
                f"out={out / 'data'}",
                "overwrite=true",
                "progress=false",
            ],
        )
    seq = load_sequence(generate(cfg))
    read = seq.read_frame_masked(0)
    res = auto_init(seq.body, seq.cameras, read.images, InitConfig(), None, read.valid)
    rec = {
        "clip": clip,
        "heading_deg": round(heading, 1),
        "frame": frame,
        "ok": res.ok,
        "init_seconds": round(res.seconds, 1),
        "reason": res.reason,
        "explained": res.explained,
    }
    gt = seq.gt["joints"][0]
    if res.pose is not None:
        rec["init_mpjpe_mm"] = float(
            np.linalg.norm(seq.body.skeleton.point_positions(torch.as_tensor(res.pose)).numpy() - gt, axis=-1).mean()
            * 1e3
        )
        trk = Tracker(seq.body, seq.cameras, tracker)
        out_step = trk.step(
            trk.init_state(torch.as_tensor(res.pose, dtype=torch.float32)[None]),
            torch.from_numpy(read.images)[None],
            torch.from_numpy(read.valid)[None],
        )
        joints = seq.body.skeleton.point_positions(out_step.pose[0].double()).numpy()
        err = np.linalg.norm(joints - gt, axis=-1) * 1e3
        rec.update(mpjpe_mm=float(err.mean()), max_joint_mm=float(err.max()), lost=bool(out_step.status[0] != 0))
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--clips", nargs="+", default=["walk", "run", "jump", "punch"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threshold", type=float, default=30.0)
    ap.add_argument("--max-frame", type=int, default=60)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "init_random"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    tracker = TrackerConfig()
    rows = []
    for i in range(args.samples):
        clip = str(rng.choice(args.clips))
        heading, frame = float(rng.uniform(0, 360)), int(rng.integers(0, args.max_frame))
        shift = rng.uniform(-0.5, 0.5, 2)
        start = time.perf_counter()
        rec = sample(clip, heading, frame, shift, out / "samples" / f"{i:02d}", tracker)
        rec["success"] = bool(rec.get("mpjpe_mm", np.inf) < args.threshold)
        rows.append(rec)
        print(
            f"{i:2d} {clip:6s} heading {heading:5.1f} frame {frame:2d}: "
            f"init {rec.get('init_mpjpe_mm', np.nan):6.1f} mm, "
            f"after the first step {rec.get('mpjpe_mm', np.nan):6.1f} mm "
            f"(max joint {rec.get('max_joint_mm', np.nan):6.1f}), "
            f"{'ok' if rec['success'] else 'FAIL'} [{time.perf_counter() - start:.0f} s, init {rec['init_seconds']} s] "
            f"{rec['reason']}",
            flush=True,
        )
    ok = sum(r["success"] for r in rows)
    lines = [
        f"# Automatic initialisation: {ok} of {len(rows)} random frames under {args.threshold:.0f} mm",
        "",
        "| # | clip | heading ° | frame | init MPJPE mm | after first step mm | max joint mm | init s | success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows):
        lines.append(
            f"| {i} | {r['clip']} | {r['heading_deg']} | {r['frame']} | {r.get('init_mpjpe_mm', float('nan')):.1f} | "
            f"{r.get('mpjpe_mm', float('nan')):.1f} | {r.get('max_joint_mm', float('nan')):.1f} | "
            f"{r['init_seconds']} | "
            f"{'yes' if r['success'] else 'no'} |"
        )
    secs = [r["init_seconds"] for r in rows]
    lines += ["", f"Median initialisation time {np.median(secs):.1f} s (2 CPU cores)."]
    (out / "results.json").write_text(json.dumps(rows, indent=1))
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
