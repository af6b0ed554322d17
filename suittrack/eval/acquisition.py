"""An acquired suit model against the ground truth of a synthetic capture, and the paper's figure 3 (row 1).

Crosses are compared without the labels (the acquired model numbers its rings and meridians its own way):
every recovered point is matched to the nearest ground-truth cross within ``match_mm``; a ground-truth cross
counts as *seen* by a view when it faces the camera with ``cos >= min_cos`` and nothing occludes it
(:func:`suittrack.body.visibility.visible_points`), and as *recovered* when a point was matched to it.
A link is wrong when the crosses its ends matched are not neighbours on a ring or a meridian.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import torch

from suittrack.acquire.pipeline import Acquisition
from suittrack.body.model import BodyModel
from suittrack.body.project import project_model
from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = ["evaluate_acquisition", "draw_wireframe", "report_markdown"]


def evaluate_acquisition(
    acq: Acquisition,
    body: BodyModel,
    pose: np.ndarray,
    crosses: np.ndarray,
    joints: np.ndarray,
    cameras: Cameras,
    min_cos: float = 0.3,
    match_mm: float = 10.0,
) -> dict[str, Any]:
    """Accuracy of an acquisition.

    Args:
        acq: the :class:`~suittrack.acquire.pipeline.Acquisition`.
        body: the true body model; pose: ``(D,)`` the true pose; crosses: ``(C, 3)`` true world crosses (in the
            order of ``body.suit.crosses()``); joints: ``(J, 3)`` true joints (``body.skeleton.point_names``).
        cameras: the rig; min_cos: facing threshold of *seen*; match_mm: matching radius, millimetres.

    Returns:
        A JSON-ready dict: ``crosses_seen_2plus``, ``crosses_recovered``, ``recovered_fraction``, ``false_points``,
        ``rmse_mm``, ``max_error_mm`` (triangulated crosses), ``model_rmse_mm`` (the acquired model's crosses at its
        pose against the true crosses seen by two views), ``links``, ``wrong_links``, ``wrong_link_fraction``,
        ``joint_errors_mm``, ``joint_error_max_mm``, ``joint_error_mean_mm``, ``segments`` (per segment: length,
        radius, ring and meridian errors and counts) and ``pose_errors_deg`` of the calibration pose.

    Raises:
        SuitTrackError: when the true body has box segments (the acquisition fits tapered cylinders only).
    """
    _check_cylinders(body)
    seen2 = _seen_by_two(body, pose, cameras, min_cos)
    nearest, dist = _nearest_crosses(acq.points, crosses)
    good = dist < match_mm * 1e-3
    recovered = np.zeros(len(crosses), bool)
    recovered[nearest[good]] = True
    wrong = _wrong_links(acq, body, nearest, good)
    return {
        "crosses_total": int(len(crosses)),
        "crosses_seen_2plus": int(seen2.sum()),
        "crosses_recovered": int(recovered[seen2].sum()),
        "recovered_fraction": float(recovered[seen2].mean()) if seen2.any() else 0.0,
        "crosses_recovered_all": int(recovered.sum()),
        "points": int(len(acq.points)),
        "false_points": int((~good).sum()),
        "rmse_mm": float(np.sqrt(np.mean(dist[good] ** 2)) * 1e3) if good.any() else float("nan"),
        "max_error_mm": float(dist[good].max() * 1e3) if good.any() else float("nan"),
        **_model_metrics(acq, crosses[seen2], match_mm),
        "links": int(len(acq.links)),
        "wrong_links": int(wrong),
        "wrong_link_fraction": float(wrong / max(len(acq.links), 1)),
        **_joint_metrics(acq, body, joints),
        "segments": _segment_errors(acq.model, body),
        "pose_errors_deg": dict(
            zip(body.skeleton.dof_names[3:], np.round(np.degrees(acq.pose[3:] - pose[3:]), 3).tolist())
        ),
        "root_error_mm": float(np.linalg.norm(acq.pose[:3] - pose[:3]) * 1e3),
        "seen_min_cos": min_cos,
    }


def _check_cylinders(body: BodyModel) -> None:
    """Raise where the true body has box segments (the acquisition fits tapered cylinders only)."""
    boxes = [s.name for s in body.suit.segments if s.shape.kind != "cylinder"]
    if boxes:
        raise SuitTrackError(
            f"evaluate_acquisition: the acquisition fits tapered cylinders; the true body has box segment(s) {boxes}"
        )


def _seen_by_two(body: BodyModel, pose: np.ndarray, cameras: Cameras, min_cos: float) -> np.ndarray:
    """``(C,)`` bool: the true crosses at ``pose`` that face two or more cameras by at least ``min_cos``."""
    c = body.suit.crosses()
    vis = visible_points(
        body,
        torch.as_tensor(pose, dtype=torch.float64),
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cameras.centers.double(),
        min_cos=min_cos,
    ).numpy()
    return vis.sum(axis=0) >= 2


def _wrong_links(acq: Acquisition, body: BodyModel, nearest: np.ndarray, good: np.ndarray) -> int:
    """The acquired links whose points are not both matched (``good``) to true crosses joined by a grid line."""
    gl = set(map(tuple, body.suit.cross_links().tolist()))
    return sum(
        (min(nearest[a], nearest[b]), max(nearest[a], nearest[b])) not in gl or not (good[a] and good[b])
        for a, b in acq.links
    )


def _model_metrics(acq: Acquisition, seen: np.ndarray, match_mm: float) -> dict[str, float]:
    """The fitted wireframe itself: the acquired model's crosses at its calibration pose, nearest to each true cross
    ``seen (C', 3)``: their RMSE within ``match_mm`` and the fraction within it."""
    from suittrack.acquire.pipeline import model_crosses

    M = model_crosses(acq.model, acq.pose)
    dm = np.linalg.norm(seen[:, None] - M[None], axis=-1).min(axis=1)
    return {
        "model_rmse_mm": float(np.sqrt(np.mean(dm[dm < match_mm * 1e-3] ** 2)) * 1e3)
        if (dm < match_mm * 1e-3).any()
        else float("nan"),
        "model_crosses_within_match": float((dm < match_mm * 1e-3).mean()) if len(dm) else 0.0,
    }


def _joint_metrics(acq: Acquisition, body: BodyModel, joints: np.ndarray) -> dict[str, Any]:
    """The acquired model's joints at its pose against the true ``joints (J, 3)``: per joint, max and mean, mm."""
    J = acq.model.skeleton.point_positions(torch.as_tensor(acq.pose, dtype=torch.float64)).numpy()
    names = body.skeleton.point_names
    jerr = np.linalg.norm(J[[acq.model.skeleton.point_names.index(n) for n in names]] - joints, axis=1) * 1e3
    return {
        "joint_errors_mm": dict(zip(names, np.round(jerr, 2).tolist())),
        "joint_error_max_mm": float(jerr.max()),
        "joint_error_mean_mm": float(jerr.mean()),
    }


def draw_wireframe(
    image: np.ndarray, acq: Acquisition, cameras: Cameras, view: int, step: float = 0.01, zoom: int = 3
) -> np.ndarray:
    """The recovered wireframe over one view (the paper's figure 3, row 1).

    The view is cropped to the suit and enlarged ``zoom`` times; drawn on it are the acquired model's grid
    curves at its calibration pose (red dots, self-occluded parts hidden), the grid links between recovered
    crosses (yellow), the recovered crosses reprojected (green circles) and the detections (blue dots).

    Args:
        image: ``(H, W)`` uint8 grey view; acq: the acquisition; cameras: the rig; view: camera index;
        step: curve sampling, metres; zoom: enlargement of the crop.

    Returns:
        ``(h, w, 3)`` uint8 BGR image.
    """
    cams = cameras.to(dtype=torch.float64)
    model = acq.model
    q = torch.as_tensor(acq.pose, dtype=torch.float64)
    cur = model.suit.curves(step)
    proj = project_model(model, cams, q, cur["segment"], cur["local"], cur["normal"], min_cos=0.0)
    vis, curve = proj.visible[view].numpy(), proj.pix[view].numpy()
    h, w = image.shape
    lo = np.clip(np.floor(curve.min(axis=0)) - 10, 0, [w - 1, h - 1]).astype(int)
    hi = np.clip(np.ceil(curve.max(axis=0)) + 10, 0, [w - 1, h - 1]).astype(int)
    crop = image[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
    out = cv2.cvtColor(cv2.resize(crop, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)

    def px(p: np.ndarray) -> tuple[int, int]:  # image pixel -> crop pixel (pixel centres at integers)
        z = (p - lo + 0.5) * zoom - 0.5
        return int(round(z[0])), int(round(z[1]))

    for p in curve[vis]:
        cv2.circle(out, px(p), 0, (0, 0, 255), -1)
    P = cams.project(torch.from_numpy(acq.points))[0][view].numpy() if len(acq.points) else np.zeros((0, 2))
    seen = acq.obs[:, view] >= 0
    for a, b in acq.links:
        if seen[a] and seen[b]:
            cv2.line(out, px(P[a]), px(P[b]), (0, 220, 255), 1, cv2.LINE_AA)
    for p in acq.detections[view].xy:
        cv2.circle(out, px(p), 1, (255, 80, 0), -1)
    for p in P[seen]:
        cv2.circle(out, px(p), zoom + 1, (0, 200, 0), 1, cv2.LINE_AA)
    return out


def report_markdown(metrics: dict[str, Any], title: str = "Model acquisition") -> str:
    """A markdown report of :func:`evaluate_acquisition`'s metrics."""
    m = metrics
    lines = [
        f"# {title}",
        "",
        f"- crosses seen by two or more views (facing cos >= {m['seen_min_cos']}): "
        f"{m['crosses_seen_2plus']} of {m['crosses_total']}",
        f"- recovered: {m['crosses_recovered']} ({100 * m['recovered_fraction']:.1f} %); "
        f"points not within 10 mm of any cross: {m['false_points']} of {m['points']}",
        f"- 3-D RMSE of the triangulated crosses: {m['rmse_mm']:.2f} mm (max {m['max_error_mm']:.2f} mm); "
        f"of the fitted model's crosses: {m['model_rmse_mm']:.2f} mm "
        f"({100 * m['model_crosses_within_match']:.1f} % of the seen crosses within 10 mm)",
        f"- links: {m['links']}, wrong: {m['wrong_links']} ({100 * m['wrong_link_fraction']:.2f} %)",
        f"- joint centres: mean {m['joint_error_mean_mm']:.1f} mm, max {m['joint_error_max_mm']:.1f} mm; "
        f"root {m['root_error_mm']:.1f} mm",
        "",
        "| joint | error (mm) |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.1f} |" for k, v in m["joint_errors_mm"].items()]
    lines += [
        "",
        "| segment | length (mm) | rx (mm) | ry (mm) | rings (ours/true) | ring heights (mm) | meridians (ours/true) "
        "| meridian angles (deg) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, s in m["segments"].items():
        rh = f"{s['ring_height_error_mm']:.2f}" if "ring_height_error_mm" in s else "-"
        lines.append(
            f"| {name} | {s['length_error_mm']:+.1f} | {s['radius_x_error_mm']:.2f} | {s['radius_y_error_mm']:.2f} | "
            f"{s['rings'][0]}/{s['rings'][1]} | {rh} | {s['meridians'][0]}/{s['meridians'][1]} | "
            f"{s['meridian_angle_error_deg']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _nearest_crosses(points: np.ndarray, crosses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each triangulated ``points (P, 3)``, its nearest true cross of ``crosses (C, 3)``: ``(P,)`` index and
    ``(P,)`` distance, metres."""
    if not len(points):
        return np.zeros(0, np.int64), np.zeros(0)
    d = np.linalg.norm(points[:, None] - crosses[None], axis=-1)
    nearest = d.argmin(axis=1)
    return nearest, d[np.arange(len(d)), nearest]


def _segment_errors(model: BodyModel, body: BodyModel) -> dict[str, dict[str, Any]]:
    """Per segment, the acquired ``model``'s shape and grid against the true ``body``'s: length and radius errors
    (mm, at the true rings), ring and meridian counts ``[acquired, true]``, ring height and meridian angle errors."""
    segments = {}
    for a, g in zip(model.suit.segments, body.suit.segments):
        h = g.grid.rings
        ra, rg = a.shape.radii(h), g.shape.radii(h)
        entry = {
            "length_error_mm": (a.shape.h_range[1] - g.shape.h_range[1]) * 1e3,
            "radius_x_error_mm": float(np.mean(np.abs(ra[0] - rg[0])) * 1e3),
            "radius_y_error_mm": float(np.mean(np.abs(ra[1] - rg[1])) * 1e3),
            "rings": [len(a.grid.rings), len(g.grid.rings)],
            "meridians": [len(a.grid.meridians), len(g.grid.meridians)],
        }
        if len(a.grid.rings) == len(g.grid.rings):
            entry["ring_height_error_mm"] = float(np.mean(np.abs(a.grid.rings - g.grid.rings)) * 1e3)
        diff = np.angle(np.exp(1j * (a.grid.meridians[:, None] - g.grid.meridians[None])))
        entry["meridian_angle_error_deg"] = float(np.degrees(np.abs(diff).min(axis=1).mean()))
        segments[a.name] = entry
    return segments
