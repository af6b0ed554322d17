"""``suittrack-report sweep=DIR``: one table and one plot of a sweep's runs.

    suittrack-report sweep=experiments/results/views        # or: python -m experiments.report experiments/results/views

Gathers every run under ``DIR``: a folder with ``experiment.json`` (written by ``suittrack-run``: the resolved
config and the metrics) or, without one, a ``metrics.json`` of ``suittrack-track`` (its ``tracker_config`` is the
config, as ``tracker.*``). The swept parameters are the config keys whose values differ between the runs (``out``
aside), in the order of the sweep's ``multirun.yaml`` ``hydra.sweeper.params`` where it has one. Writes, under
``DIR`` (or ``--out``):

* ``report.md``: one row per run (its folder, the swept parameters, its status: ``ok`` or ``failed: <the one-line
  error>`` for a run whose ``experiment.json`` says ``"status": "failed"``, MPJPE mean and max in mm, joint-angle RMSE
  in degrees, the segments' pose error (translation mean and max in mm, rotation mean and max in degrees), PCK@50 mm,
  frames lost, tracker frames/s; ``n/a`` where a failed run has none), sorted by the parameters; a
  ``runs/*`` folder without results is listed as incomplete;
* ``report.json``: the same rows (``status`` ``ok`` or ``failed``, and ``error``);
* ``mpjpe.png``: MPJPE mean (solid) and max (dashed) against the first swept parameter, one line per value of
  the second where there are two; against the run's folder where there is none or more than two.

An empty or missing folder is one ``error: ...`` line and exit status 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from suittrack.errors import SuitTrackError

__all__ = ["gather", "swept_keys", "write_report", "main"]

METRICS = [
    ("mpjpe_mm", "MPJPE mean (mm)"),
    ("mpjpe_max_mm", "MPJPE max (mm)"),
    ("angle_rmse_deg", "angle RMSE (deg)"),
    ("seg_trans_mean_mm", "segment trans. mean (mm)"),
    ("seg_trans_max_mm", "segment trans. max (mm)"),
    ("seg_rot_mean_deg", "segment rot. mean (deg)"),
    ("seg_rot_max_deg", "segment rot. max (deg)"),
    ("pck50", "PCK@50"),
    ("frames_lost", "frames lost"),
    ("tracker_fps", "fps"),
]
_IGNORED = {"out"}


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: tuple(d) if isinstance(d, list) else d}


def _read_json(path: Path) -> dict | None:
    """A run record: the JSON object in ``path``; a valid JSON document that is not an object (a list, a number) is
    not a run of ours and is skipped with a warning (``None``)."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SuitTrackError(f"{path}: not a readable JSON file ({exc.__class__.__name__})") from exc
    if not isinstance(rec, dict):
        print(f"warning: {path}: skipped (expected a JSON object, got a {type(rec).__name__})", file=sys.stderr)
        return None
    return rec


def _visible(path: Path, root: Path) -> bool:
    return not any(part.startswith(".") for part in path.relative_to(root).parts)


def gather(sweep: str | Path) -> list[dict]:
    """The runs under ``sweep``: ``[{"run": folder relative to sweep, "config": {dotted key: value}, "metrics": {...},
    "status": "ok" | "failed", "error": the one-line reason or None}]``.

    Raises:
        SuitTrackError: ``sweep`` is missing, not a folder, or holds no run.
    """
    root = Path(sweep)
    if not root.exists():
        raise SuitTrackError(f"{root}: no such folder")
    if not root.is_dir():
        raise SuitTrackError(f"{root}: not a folder")
    runs: list[dict] = []
    covered: set[Path] = set()
    for path in sorted(root.rglob("experiment.json")):
        if not _visible(path, root):
            continue
        rec = _read_json(path)
        if rec is None:
            continue
        folder = path.parent
        covered.add(folder)
        failed = rec.get("status") == "failed"
        runs.append(
            {
                "run": str(folder.relative_to(root)),
                "config": _flatten(rec.get("config") or {}),
                "metrics": rec.get("metrics") or {},
                "status": "failed" if failed else "ok",
                "error": (rec.get("error") or "unknown error") if failed else None,
            }
        )
    for path in sorted(root.rglob("metrics.json")):
        if not _visible(path, root) or any(p in covered for p in path.parents):
            continue
        rec = _read_json(path)
        if rec is None:
            continue
        runs.append(
            {
                "run": str(path.parent.relative_to(root)),
                "config": _flatten({"tracker": rec.get("tracker_config") or {}}),
                "metrics": {k: rec.get(k) for k, _ in METRICS},
                "status": "ok",
                "error": None,
            }
        )
    if not runs:
        raise SuitTrackError(
            f"{root}: no experiment.json or metrics.json under it (run a sweep first: suittrack-run sweep=NAME)"
        )
    return runs


def _sweeper_order(root: Path) -> list[str]:
    path = root / "multirun.yaml"
    if not path.is_file():
        return []
    try:
        from omegaconf import OmegaConf

        params = OmegaConf.to_container(OmegaConf.load(path)).get("hydra", {}).get("sweeper", {}).get("params") or {}
        return [str(k) for k in params]
    except Exception:  # a damaged multirun.yaml only loses the column order
        return []


def swept_keys(runs: list[dict], order: list[str] | None = None) -> list[str]:
    """The config keys whose values differ between ``runs`` (``out`` aside), after the keys of ``order`` (the
    sweeper's parameters) that the runs have, which count even where the runs do not differ in them (one run)."""
    keys = sorted({k for r in runs for k in r["config"]} - _IGNORED)
    differ = [k for k in keys if len({repr(r["config"].get(k)) for r in runs}) > 1]
    first = [k for k in (order or []) if k in keys]
    return first + [k for k in differ if k not in first]


def _sort_key(value: Any) -> tuple:
    if isinstance(value, (int, float)):  # bools too
        return (0, float(value), "")
    return (1, 0.0, repr(value))


def _fmt(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _num(value: Any) -> float:
    try:
        return float(value) if value is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


def _plot(rows: list[dict], params: list[str], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    if 1 <= len(params) <= 2:
        x_key = params[0]
        groups: dict[str, list[dict]] = {}
        for r in rows:
            label = f"{params[1]}={_fmt(r['config'].get(params[1]))}" if len(params) == 2 else ""
            groups.setdefault(label, []).append(r)
        xs_all = [r["config"].get(x_key) for r in rows]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs_all)
        cats: list[Any] = []
        for v in sorted(xs_all, key=_sort_key):
            if repr(v) not in [repr(c) for c in cats]:
                cats.append(v)
        reprs = [repr(c) for c in cats]
        for label, grp in groups.items():
            grp = sorted(grp, key=lambda r: _sort_key(r["config"].get(x_key)))
            xs = [r["config"].get(x_key) if numeric else reprs.index(repr(r["config"].get(x_key))) for r in grp]
            (line,) = ax.plot(xs, [_num(r["metrics"].get("mpjpe_mm")) for r in grp], "o-", label=label or "mean")
            ax.plot(
                xs,
                [_num(r["metrics"].get("mpjpe_max_mm")) for r in grp],
                "s--",
                color=line.get_color(),
                alpha=0.6,
                label=(f"{label} max" if label else "max"),
            )
        if not numeric:
            ax.set_xticks(range(len(cats)), [_fmt(c) for c in cats])
        elif len(cats) <= 12:
            ax.set_xticks([float(c) for c in cats], [_fmt(c) for c in cats])
        ax.set_xlabel(x_key)
    else:
        xs = list(range(len(rows)))
        ax.plot(xs, [_num(r["metrics"].get("mpjpe_mm")) for r in rows], "o-", label="mean")
        ax.plot(xs, [_num(r["metrics"].get("mpjpe_max_mm")) for r in rows], "s--", alpha=0.6, label="max")
        ax.set_xticks(xs, [r["run"] for r in rows], rotation=30, ha="right", fontsize=7)
        ax.set_xlabel("run")
    ax.set_ylabel("MPJPE (mm)")
    ys = [
        v
        for r in rows
        for v in (_num(r["metrics"].get("mpjpe_mm")), _num(r["metrics"].get("mpjpe_max_mm")))
        if v > 0 and math.isfinite(v)
    ]
    if ys and max(ys) / min(ys) > 50:  # a failure beside mm-level runs: log scale
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(sweep: str | Path, out: str | Path | None = None) -> dict:
    """Gather the runs under ``sweep`` and write ``report.md``, ``report.json`` and ``mpjpe.png`` under ``out``
    (default ``sweep``). Returns ``{"params": [...], "rows": [...], "files": [...]}``."""
    root = Path(sweep)
    runs = gather(root)
    params = swept_keys(runs, _sweeper_order(root))
    rows = sorted(runs, key=lambda r: tuple(_sort_key(r["config"].get(k)) for k in params) + (r["run"],))
    dest = Path(out) if out is not None else root
    dest.mkdir(parents=True, exist_ok=True)
    header = ["run", *params, "status", *(label for _, label in METRICS)]
    failed = sum(r["status"] == "failed" for r in rows)
    lines = [
        f"# {root.name}: {len(rows)} runs" + (f", {failed} failed" if failed else ""),
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for r in rows:
        status = "ok" if r["status"] == "ok" else "failed: " + r["error"].replace("|", "\\|")
        cells = [
            r["run"],
            *(_fmt(r["config"].get(k)) for k in params),
            status,
            *(_fmt(r["metrics"].get(k)) for k, _ in METRICS),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    frames = {r["config"].get("frames") for r in rows} - {None}
    if frames:
        lines += ["", f"frames: {', '.join(_fmt(f) for f in sorted(frames))}"]
    done = {r["run"] for r in rows}
    incomplete = sorted(
        str(p.relative_to(root))
        for p in (root / "runs").glob("*")
        if p.is_dir() and not p.name.startswith(".") and str(p.relative_to(root)) not in done
    )
    if incomplete:  # a run that failed or is still running
        lines += ["", f"incomplete (no experiment.json): {', '.join(incomplete)}"]
    (dest / "report.md").write_text("\n".join(lines) + "\n")
    table = [
        {
            "run": r["run"],
            **{k: r["config"].get(k) for k in params},
            "status": r["status"],
            "error": r["error"],
            **{k: r["metrics"].get(k) for k, _ in METRICS},
        }
        for r in rows
    ]
    (dest / "report.json").write_text(json.dumps({"sweep": str(root), "params": params, "rows": table}, indent=1))
    _plot(rows, params, dest / "mpjpe.png", root.name)
    return {
        "params": params,
        "rows": table,
        "files": [str(dest / n) for n in ("report.md", "report.json", "mpjpe.png")],
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="suittrack-report", description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep folder (sweep=DIR or DIR)")
    ap.add_argument("--out", default=None, help="where to write (default: the sweep folder)")
    args = ap.parse_args(argv)
    sweep = args.sweep[len("sweep=") :] if args.sweep.startswith("sweep=") else args.sweep
    out = args.out
    try:
        res = write_report(sweep, out)
    except SuitTrackError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        sys.exit(1)
    print(Path(res["files"][0]).read_text(), end="")
    print(f"wrote {', '.join(res['files'])}")


if __name__ == "__main__":
    main()
