"""Crosses for tracking, measured: detection against the projected ground truth, labels, one-ring offsets, and times.

    python -m experiments.bench_crosses [--data DIR ...] [--frames 10] [--noise 0 8] [--repeats 3] [--threads 1]

Without ``--data`` the walk is rendered on the ``ring5`` rig (5 views, 640x480) for ``--frames`` frames at every
``--noise`` sigma (grey levels) into a temporary folder. For every frame, at the true pose:

* detection (:func:`suittrack.track.crosses.detect_frame_crosses` on the tracker's own binary edge maps, threshold
  150, in the region of the projected body grown by 24 px, as the tracker's): recall of the true crosses facing the
  camera at cos >= 0.5 and >= 0.3 (a detection within 1.5 px), precision (detections within 1.5 px of a visible
  true cross), median error of four-armed crosses and of T-junctions, ms per view (median);
* labels (:func:`suittrack.track.cross_labels.label_frame` on :func:`suittrack.track.cross_table.predict_crosses`
  at the true pose): the fraction of true-matched detections labelled with their cross, wrong and unlabelled ones,
  ms per frame for the prediction and for the labelling;
* slips: every segment's transform moved along its bone by +1 and by -1 ring spacing (its ring ``r`` predicted where
  ring ``r +- 1`` is): the fraction of cases whose offsets are exactly that on that segment and 0 on the others; and
  moved by 0.3 spacing: the fraction with every offset 0.

Times are wall-clock medians over ``--repeats`` runs (after one warm-up) on this machine; on a shared machine they
say more about the load than about the code: the load average is printed beside them. The markdown table is printed
and written to ``experiments/results/crosses/table.md``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import torch
from scipy.spatial import cKDTree

from suittrack.body.visibility import ShapeTable, visible_points
from suittrack.edges.preprocess import body_rois, edge_maps
from suittrack.io.dataset import load_sequence
from suittrack.track.cross_labels import label_frame
from suittrack.track.cross_table import CrossTable, predict_crosses
from suittrack.track.crosses import detect_frame_crosses

PAD = 4
T = TypeVar("T")


def _render(out: Path, frames: int, noise: float) -> Path:
    from hydra import compose, initialize_config_dir

    from suittrack.hydra_app import CONFIG_DIR
    from synth.generate import generate

    overrides = [f"frames={frames}", f"out={out}", "progress=false", f"render.noise_sigma={noise}"]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return Path(generate(compose(config_name="synth", overrides=overrides)))


def _timed(fn: Callable[..., T], repeats: int, *args: Any) -> tuple[T, float]:
    """``fn(*args)`` and the median seconds of ``repeats`` more calls."""
    out = fn(*args)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - t)
    return out, statistics.median(times)


def _shift(frames: torch.Tensor, s: int, rings: float, spacing: float) -> torch.Tensor:
    T = torch.eye(4, dtype=frames.dtype)
    T[2, 3] = rings * spacing
    out = frames.clone()
    out[:, s] = out[:, s] @ T
    return out


def _detection(seq, t, pose, det, true) -> dict[str, list[float]]:
    c = seq.body.suit.crosses()
    args = (torch.as_tensor(c["segment"]), torch.as_tensor(c["local"]), torch.as_tensor(c["normal"]))
    cams = seq.cameras.to(dtype=torch.float64)
    facing = {k: visible_points(seq.body, pose[0], *args, cams.centers, min_cos=k).numpy() for k in (0.3, 0.5)}
    out: dict[str, list[float]] = {"hit05": [], "n05": [], "hit03": [], "n03": [], "good": [], "found": []}
    out.update({"err4": [], "err3": []})
    for v, d in enumerate(det[0]):
        pix = true.pix[0, v]
        dist = cKDTree(d.xy).query(pix)[0] if len(d) else np.full(len(pix), np.inf)
        for k, key in ((0.5, "05"), (0.3, "03")):
            out["hit" + key].append(float((dist[facing[k][v]] < 1.5).sum()))
            out["n" + key].append(float(facing[k][v].sum()))
        vis = np.flatnonzero(true.visible[0, v])
        dd, j = cKDTree(pix[vis]).query(d.xy) if len(d) else (np.zeros(0), np.zeros(0, int))
        ok = dd < 1.5
        out["good"].append(float(ok.sum()))
        out["found"].append(float(len(d)))
        e = np.linalg.norm(d.xy[ok] - pix[vis[j[ok]]], axis=1)
        out["err4"] += list(e[d.arms[ok] == 4])
        out["err3"] += list(e[d.arms[ok] == 3])
    return out


def _labels(det, true, labels) -> tuple[int, int, int, int]:
    right = wrong = none = n = 0
    for v, d in enumerate(det[0]):
        vis = np.flatnonzero(true.visible[0, v])
        dd, j = cKDTree(true.pix[0, v, vis]).query(d.xy) if len(d) else (np.zeros(0), np.zeros(0, int))
        truth = np.where(dd < 1.5, vis[j], -1)
        cross = labels.views[0][v].cross
        ok = truth >= 0
        right += int((cross[ok] == truth[ok]).sum())
        wrong += int(((cross[ok] != truth[ok]) & (cross[ok] >= 0)).sum())
        none += int((cross[ok] < 0).sum())
        n += int(ok.sum())
    return right, wrong, none, n


def measure(path: Path, repeats: int) -> dict[str, float]:
    """Every figure of the module docstring on the dataset at ``path``."""
    seq = load_sequence(path)
    cams = seq.cameras
    body = seq.body
    table = CrossTable.from_suit(body.suit, torch.float32)
    shapes = ShapeTable.from_suit(body.suit, torch.float32, "cpu")
    acc: dict[str, list[float]] = {}
    slips = [0, 0]
    near = [0, 0]
    times: dict[str, list[float]] = {"detect": [], "predict": [], "label": []}
    lab_counts = np.zeros(4)
    for t in range(seq.num_frames):
        pose = torch.as_tensor(seq.gt["pose"][t : t + 1])
        frames = body.skeleton.segment_transforms(pose.float())
        true, dt_pred = _timed(predict_crosses, repeats, table, frames, cams, shapes)
        valid = torch.ones(true.pix.shape[:3], dtype=torch.bool)
        rois = body_rois(torch.as_tensor(true.pix), valid, cams.sizes, 24).numpy()
        images = seq.read_frame(t)[None]
        maps = edge_maps(images, rois, "binary", 150.0, pad=PAD)
        det, dt_det = _timed(detect_frame_crosses, repeats, images, rois, maps, PAD)
        labels, dt_lab = _timed(label_frame, repeats, det, true, table)
        times["detect"].append(dt_det / images.shape[1])
        times["predict"].append(dt_pred)
        times["label"].append(dt_lab)
        for k, v in _detection(seq, t, pose, det, true).items():
            acc.setdefault(k, []).extend(v)
        lab_counts += _labels(det, true, labels)
        for s, seg in enumerate(body.suit.segments):
            spacing = float(seg.grid.rings[1] - seg.grid.rings[0])
            for rings in (1, -1):
                got = label_frame(det, predict_crosses(table, _shift(frames, s, rings, spacing), cams, shapes), table)
                want = np.zeros(len(body.suit.segments), np.int64)
                want[s] = rings
                slips[0] += int((got.offset[0] == want).all())
                slips[1] += 1
            got = label_frame(det, predict_crosses(table, _shift(frames, s, 0.3, spacing), cams, shapes), table)
            near[0] += int((got.offset == 0).all())
            near[1] += 1
    s = {k: float(np.sum(v)) for k, v in acc.items() if k not in ("err4", "err3")}
    return {
        "recall_05": s["hit05"] / s["n05"],
        "recall_03": s["hit03"] / s["n03"],
        "precision": s["good"] / s["found"],
        "err4_px": float(np.median(acc["err4"])),
        "err3_px": float(np.median(acc["err3"])),
        "detect_ms_view": 1000 * statistics.median(times["detect"]),
        "predict_ms_frame": 1000 * statistics.median(times["predict"]),
        "label_ms_frame": 1000 * statistics.median(times["label"]),
        "labels_right": lab_counts[0] / lab_counts[3],
        "labels_wrong": lab_counts[1],
        "labels_none": lab_counts[2],
        "labels_n": lab_counts[3],
        "slips_found": slips[0] / slips[1],
        "slips_n": slips[1],
        "near_zero": near[0] / near[1],
        "frames": seq.num_frames,
    }


def table(rows: list[tuple[str, dict[str, float]]]) -> str:
    """The markdown table of :func:`measure`'s figures, one row per dataset."""
    head = (
        "| data | frames | recall cos>=0.5 | recall cos>=0.3 | precision | median err 4 arms / T (px) | "
        "labels right (wrong, none / n) | one-ring slips found | 0.3-step: no offset | ms: detect/view, "
        "predict, label/frame |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {name} | {r['frames']:.0f} | {r['recall_05']:.3f} | {r['recall_03']:.3f} | {r['precision']:.3f} | "
        f"{r['err4_px']:.3f} / {r['err3_px']:.3f} | {r['labels_right']:.4f} ({r['labels_wrong']:.0f}, "
        f"{r['labels_none']:.0f} / {r['labels_n']:.0f}) | {r['slips_found']:.3f} of {r['slips_n']:.0f} | "
        f"{r['near_zero']:.3f} | {r['detect_ms_view']:.2f}, {r['predict_ms_frame']:.2f}, {r['label_ms_frame']:.2f} |"
        for name, r in rows
    ]
    return head + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", nargs="*", default=None, help="dataset folders (default: render the walk)")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--noise", type=float, nargs="*", default=[0.0, 8.0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="torch and OpenCV threads (0: unchanged)")
    ap.add_argument("--out", default="experiments/results/crosses/table.md")
    args = ap.parse_args(argv)
    if args.threads > 0:
        import cv2

        torch.set_num_threads(args.threads)
        cv2.setNumThreads(args.threads)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = [(Path(p).name, Path(p)) for p in args.data] if args.data else []
        for sigma in [] if args.data else args.noise:
            paths.append((f"walk ring5 noise {sigma:g}", _render(Path(tmp) / f"walk{sigma:g}", args.frames, sigma)))
        for name, path in paths:
            rows.append((name, measure(path, args.repeats)))
            print(f"{name}: done (load average {os.getloadavg()[0]:.1f})", file=sys.stderr)
    text = table(rows) + f"\nload average at the end: {os.getloadavg()[0]:.1f} (2 shared CPU cores)\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
