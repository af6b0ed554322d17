"""The README's accuracy rows, re-measured: one ``suittrack-run`` per row, a markdown table of what they print.

    python -m experiments.accuracy_table [--out /tmp/accuracy] [--rows paper_walk rigid_mono ...] [--set key=value ...]

Each row renders its sequence and tracks it from the true first pose (``init=auto`` rows from the images) with the
experiment's config; ``--set`` adds Hydra overrides to every row (``tracker.sites.reselect=false``). Writes
``table.md`` and ``table.json`` under ``--out`` (the runs under ``<out>/<row>``) and prints each row as it ends. A row
that fails is reported with its last line and the others go on. All rows: 12 minutes on 2 cores shared by two runs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROWS: dict[str, str] = {
    "paper_walk": "experiment=paper_walk",
    "deepmimic_walk": "experiment=deepmimic_walk",
    "paper_turn": "experiment=paper_turn",
    "walk_noise": "experiment=paper_walk render.noise_sigma=8 render.blur_px=1",
    "mismatch": "experiment=paper_walk render.cross_jitter_mm=10 render.dim_error_pct=3 frames=40 recover=false",
    "occluded": "experiment=paper_walk_occluded",
    "walk_2x": "experiment=paper_walk_2x",
    "walk_3x": "experiment=paper_walk_3x",
    "walk_auto": "experiment=paper_walk init=auto",
    "turn_auto": "experiment=paper_turn init=auto",
    "rigid_mono": "experiment=rigid_mono",
    "rigid_mono_noise": "experiment=rigid_mono_noise",
    "rigid_box_mono": "experiment=rigid_box_mono",
    "rigid_box_mono_noise": "experiment=rigid_box_mono_noise",
    "paper_acquire": "experiment=paper_acquire",
}
COLUMNS = ("mpjpe_mm", "angle_rmse_deg", "seg_trans_mean_mm", "seg_rot_mean_deg", "frames_lost", "tracker_fps")


def run_row(name: str, overrides: list[str], out: Path) -> dict[str, float | str]:
    """One row through ``suittrack-run`` (``experiments.run``): the numbers of the line it prints (``COLUMNS`` and
    any ``init_*``, ``acquire_*`` or ``occluded_*``), ``seconds``, or ``error`` with the run's last line."""
    args = [*ROWS[name].split(), *overrides, f"out={out / name}", "overwrite=true", "video=false", "progress=false"]
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "experiments.run", *args], capture_output=True, text=True)
    seconds = round(time.perf_counter() - start, 1)
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines or "=" not in lines[-1]:
        tail = (done.stderr or done.stdout).strip().splitlines()
        return {"error": tail[-1] if tail else f"exit status {done.returncode}", "seconds": seconds}
    fields = lines[-1].split(": ", 1)[1].rsplit("  (", 1)[0].split(", ")
    return {**{k: float(v) for k, v in (f.split("=", 1) for f in fields)}, "seconds": seconds}


def table(results: dict[str, dict[str, float | str]]) -> str:
    """The rows as a markdown table (``COLUMNS``; extra numbers and errors in the last column)."""
    lines = ["| row | " + " | ".join(COLUMNS) + " | other |", "|---" * (len(COLUMNS) + 2) + "|"]
    for name, r in results.items():
        cells = [f"{r[c]:.3g}" if isinstance(r.get(c), float) else str(r.get(c, "-")) for c in COLUMNS]
        other = ", ".join(
            f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items() if k not in COLUMNS
        )
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {other} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("/tmp/accuracy"))
    ap.add_argument("--rows", nargs="+", choices=sorted(ROWS), default=list(ROWS))
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="Hydra overrides for every row")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, float | str]] = {}
    for name in args.rows:
        results[name] = run_row(name, args.set, args.out)
        print(name, json.dumps(results[name]), flush=True)
        (args.out / "table.json").write_text(json.dumps(results, indent=1))
        (args.out / "table.md").write_text(table(results))
    print(table(results))


if __name__ == "__main__":
    main()
