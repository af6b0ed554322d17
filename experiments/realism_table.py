"""Issue 17's table: each realism condition of the generator applied to paper_walk (tracked with the exact model) and
to paper_acquire (the model acquired from the capture, then the walk tracked with it), all with the default configs.

    python -m experiments.realism_table [--frames 30] [--rows clean blur2 ...] [--acquire] [--out DIR]

Each row is one ``suittrack-run`` (:func:`experiments.run.run_experiment`) of ``experiment=paper_walk`` (or
``paper_acquire`` with ``--acquire``) with the row's overrides, ``--frames`` frames (30 by default: the sweeps' length),
no video; rows already in ``table.json`` stay unless run again; ``--no-recover`` leaves lost frames lost
(``recover=false``: each re-initialisation from the images costs
about 25 s on 2 cores, up to 20 per run). Prints one line per row and writes ``table.md`` and ``table.json`` under
``--out`` (default
``experiments/results/realism_table``; the runs under ``runs/<row>`` there) and ``table_issue.md`` (the issue's layout;
``--report --rows`` with no run left to do, e.g. ``--no-walk --rows clean``, only prints it). A row that fails is
reported with its
one-line error and the others go on.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from hydra import compose, initialize_config_dir

from experiments.run import error_line, run_experiment
from suittrack.hydra_app import CONFIG_DIR

__all__ = ["ROWS", "Row", "RowResult", "run_row"]


@dataclass(frozen=True)
class Row:
    """One condition: a name, what it is, its ``suittrack-run`` overrides, and whether the acquisition table has it."""

    name: str
    label: str
    overrides: tuple[str, ...]
    tracking: bool = True
    acquisition: bool = True


_ALL = (
    "render.blur_px=2",
    "render.exposure_s=0.02",
    "motion.time_scale=2",
    "render.codec=jpeg",
    "render.quality=70",
    "render.shot_sigma=8",
    "render.noise_sigma=2",
    "render.calib_error_px=0.5",
    "render.cloth_slip_mm=10",
    "render.dim_error_pct=3",
    "render.cross_jitter_mm=10",
)

ROWS = (
    Row("clean", "clean (no effect)", ()),
    Row("blur2", "blur 2 px", ("render.blur_px=2",)),
    Row("blur3", "blur 3 px", ("render.blur_px=3",)),
    Row(
        "shutter", "shutter 1/50 s at 2x walking speed", ("render.exposure_s=0.02", "motion.time_scale=2"), True, False
    ),
    Row("jpeg70", "JPEG q 70", ("render.codec=jpeg", "render.quality=70")),
    Row("h264", "H.264 crf 23 (quality 55)", ("render.codec=h264", "render.quality=55")),
    Row("shot8", "shot noise sigma 8 at white + read noise 2", ("render.shot_sigma=8", "render.noise_sigma=2")),
    Row("calib05", "calibration error 0.5 px", ("render.calib_error_px=0.5",)),
    Row("cloth10", "cloth slip 10 mm", ("render.cloth_slip_mm=10",)),
    Row(
        "mismatch",
        "3 % dimensions + 10 mm cross jitter",
        ("render.dim_error_pct=3", "render.cross_jitter_mm=10"),
        True,
        False,
    ),
    Row("subject2", "body=subject2", ("body=subject2",), False, True),
    Row("tall_broad", "body=tall_broad (1.95 m, broad)", ("body=tall_broad",), False, True),
    Row("all", "all of the above at once", _ALL),
    # not in the issue's table: a control for the shutter row, and the other effects of item 1
    Row("speed2x", "2x walking speed, no exposure (the shutter row's control)", ("motion.time_scale=2",), True, False),
    Row("rolling", "rolling shutter 20 ms readout", ("render.readout_s=0.02",), True, False),
    Row("sync3", "sync jitter 3 ms", ("render.sync_jitter_ms=3",), True, False),
    Row(
        "lit_gain",
        "lit, moving light 30 deg/s, gain +-20 %, vignetting 0.3",
        ("render=lit", "render.light_motion_deg_s=30", "render.gain_spread=0.2", "render.vignetting=0.3"),
        True,
        False,
    ),
    # acquisition conditions no fix was tuned on
    Row(
        "shot6_jpeg80",
        "shot noise sigma 6 + read noise 2, then JPEG q 80",
        ("render.shot_sigma=6", "render.noise_sigma=2", "render.codec=jpeg", "render.quality=80"),
        False,
        True,
    ),
    Row(
        "subject2_jpeg70",
        "body=subject2, JPEG q 70",
        ("body=subject2", "render.codec=jpeg", "render.quality=70"),
        False,
    ),
)


@dataclass
class RowResult:
    """One row's figures (``None`` where the run has none), or its error."""

    row: str
    experiment: str
    status: str
    mpjpe_mm: float | None = None
    mpjpe_max_mm: float | None = None
    frames_lost: int | None = None
    frames: int | None = None
    acquire_joint_error_max_mm: float | None = None
    acquire_recovered_fraction: float | None = None
    seconds: float | None = None
    error: str | None = None


def run_row(row: Row, experiment: str, frames: int, out: Path, recover: bool = True) -> RowResult:
    """Run ``row`` on ``experiment`` (``paper_walk`` or ``paper_acquire``) into ``out / runs / <experiment>-<row>``;
    ``recover=False`` does not re-initialise lost frames from their images (``suittrack-run recover=false``)."""
    overrides = [
        f"experiment={experiment}",
        f"frames={frames}",
        "video=false",
        "progress=false",
        "overwrite=true",
        f"out={out / 'runs' / f'{experiment}-{row.name}'}",
        *row.overrides,
        *([] if recover else ["recover=false"]),
    ]
    start = time.perf_counter()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose(config_name="run", overrides=overrides)
        m = run_experiment(cfg)
    except Exception as exc:
        return RowResult(row.name, experiment, "failed", error=error_line(exc), seconds=time.perf_counter() - start)
    return RowResult(
        row.name,
        experiment,
        "ok",
        mpjpe_mm=m.get("mpjpe_mm"),
        mpjpe_max_mm=m.get("mpjpe_max_mm"),
        frames_lost=m.get("frames_lost"),
        frames=frames,
        acquire_joint_error_max_mm=m.get("acquire_joint_error_max_mm"),
        acquire_recovered_fraction=m.get("acquire_recovered_fraction"),
        seconds=time.perf_counter() - start,
    )


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def _line(r: RowResult, label: str) -> str:
    if r.status != "ok":
        return f"| {label} | {r.experiment} | failed: {r.error} | | | | |"
    return (
        f"| {label} | {r.experiment} | {_fmt(r.mpjpe_mm)} | {_fmt(r.mpjpe_max_mm, '.1f')} | {r.frames_lost}/{r.frames} "
        f"| {_fmt(r.acquire_joint_error_max_mm, '.1f')} | {_fmt(r.seconds, '.0f')} |"
    )


def issue_table(results: list[RowResult]) -> str:
    """The issue's layout: one line per condition, the tracking cell (MPJPE mean, max, lost frames) and the acquisition
    cell (acquired joints' largest error; the walk tracked with the acquired model)."""
    by = {(r.row, r.experiment): r for r in results}

    def cell(r: RowResult | None, acquired: bool) -> str:
        if r is None:
            return "-"
        if r.status != "ok":
            return f"failed: {(r.error or '')[:90]}"
        walk = f"{_fmt(r.mpjpe_mm)} mm (max {_fmt(r.mpjpe_max_mm, '.0f')}, {r.frames_lost}/{r.frames} lost)"
        return f"{_fmt(r.acquire_joint_error_max_mm, '.1f')} mm; {walk}" if acquired else walk

    lines = [
        "| condition | paper_walk: MPJPE (max, lost) | paper_acquire: joints max; walk with the acquired model |",
        "|---|---|---|",
    ]
    for row in ROWS:
        walk, acq = by.get((row.name, "paper_walk")), by.get((row.name, "paper_acquire"))
        if walk is not None or acq is not None:
            lines.append(f"| {row.label} | {cell(walk, False)} | {cell(acq, True)} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rows", nargs="+", default=[r.name for r in ROWS], choices=[r.name for r in ROWS])
    ap.add_argument("--acquire", action="store_true", help="the acquisition rows (paper_acquire) too")
    ap.add_argument("--walk", action=argparse.BooleanOptionalAction, default=True, help="the tracking rows")
    ap.add_argument(
        "--recover",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="re-initialise lost frames from their images (suittrack-run's default); --no-recover: faster when lost",
    )
    ap.add_argument("--report", action="store_true", help="at the end, print the table in the issue's layout")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "realism_table"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    labels = {r.name: r.label for r in ROWS}
    header = [
        "| condition | experiment | MPJPE mm | max mm | lost | acquired joints max mm | s |",
        "|---|---|---|---|---|---|---|",
    ]
    table = out / "table.json"
    kept = [RowResult(**r) for r in json.loads(table.read_text())] if table.exists() else []  # earlier rows stay
    jobs = [(r, "paper_walk") for r in ROWS if r.name in args.rows and r.tracking and args.walk]
    jobs += [(r, "paper_acquire") for r in ROWS if r.name in args.rows and r.acquisition and args.acquire]
    print("\n".join(header), flush=True)
    for row, experiment in jobs:
        result = run_row(row, experiment, args.frames, out, args.recover)
        print(_line(result, labels[row.name]), flush=True)
        kept = [r for r in kept if (r.row, r.experiment) != (row.name, experiment)] + [result]
        order = {
            (r.name, e): k for k, (r, e) in enumerate((r, e) for e in ("paper_walk", "paper_acquire") for r in ROWS)
        }
        kept.sort(key=lambda r: order.get((r.row, r.experiment), len(order)))
        table.write_text(json.dumps([asdict(r) for r in kept], indent=1))
        (out / "table.md").write_text("\n".join([*header, *(_line(r, labels[r.row]) for r in kept)]) + "\n")
        (out / "table_issue.md").write_text(issue_table(kept))
    if args.report:
        print(issue_table(kept), end="")


if __name__ == "__main__":
    main()
