"""Pose-error metrics of a tracked sequence against ground truth.

Conventions: poses are ``(T, D)`` vectors in the body model's pose order (DESIGN.md); positions are world
metres and angles radians in data, while :func:`evaluate` reports millimetres and degrees (a human-facing
report). Rotations are ``(*, 3, 3)`` matrices; the error between two rotations is the geodesic angle of
``R1^T R2`` in ``[0, pi]``. Every metric works for any body spec, down to one rigid segment with a 6-DOF root.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import Skeleton
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotvec_to_rotmat
from suittrack.track.types import STATUS_LOST, STATUS_OK

__all__ = ["mpjpe", "geodesic_angle", "evaluate", "STATUS_OK", "STATUS_LOST"]


def _as_tensor(x: Any, name: str) -> torch.Tensor:
    """``x`` (numpy array, tensor or nested list) as a float64 CPU tensor."""
    try:
        t = torch.as_tensor(np.asarray(x.detach().cpu() if isinstance(x, torch.Tensor) else x, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise SuitTrackError(f"{name}: expected a numeric array ({exc})") from None
    return t


def mpjpe(pred: torch.Tensor | np.ndarray, gt: torch.Tensor | np.ndarray) -> torch.Tensor:
    """Per-joint, per-frame Euclidean position error.

    Args:
        pred: ``(*, T, J, 3)`` predicted joint positions, metres.
        gt: ``(*, T, J, 3)`` ground-truth positions (same shape).

    Returns:
        ``(*, T, J)`` errors, metres (float64 for numpy input, the promoted dtype for tensors).
    """
    if not isinstance(pred, torch.Tensor):
        pred = _as_tensor(pred, "pred")
    if not isinstance(gt, torch.Tensor):
        gt = _as_tensor(gt, "gt")
    if pred.ndim < 3 or pred.shape[-1] != 3:
        raise SuitTrackError(f"mpjpe: pred: expected shape (*, T, J, 3), got {tuple(pred.shape)}")
    if pred.shape != gt.shape:
        raise SuitTrackError(f"mpjpe: pred and gt shapes differ: {tuple(pred.shape)} vs {tuple(gt.shape)}")
    return torch.linalg.vector_norm(pred - gt, dim=-1)


def geodesic_angle(R1: torch.Tensor, R2: torch.Tensor) -> torch.Tensor:
    """Geodesic distance between rotations, the angle of ``R1^T R2``.

    Uses ``atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2)``, which is accurate over the whole range, including
    angles near 0 and near pi where ``arccos`` of the trace loses precision.

    Args:
        R1: ``(*, 3, 3)`` rotation matrices.
        R2: ``(*, 3, 3)`` rotation matrices (broadcast against ``R1``).

    Returns:
        ``(*,)`` angles in ``[0, pi]``, radians.
    """
    if not isinstance(R1, torch.Tensor):
        R1 = _as_tensor(R1, "R1")
    if not isinstance(R2, torch.Tensor):
        R2 = _as_tensor(R2, "R2")
    if R1.shape[-2:] != (3, 3) or R2.shape[-2:] != (3, 3):
        raise SuitTrackError(
            f"geodesic_angle: expected (*, 3, 3) rotations, got {tuple(R1.shape)} and {tuple(R2.shape)}"
        )
    R = R1.transpose(-1, -2) @ R2
    cos = ((R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1) / 2).clamp(-1.0, 1.0)
    skew = torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], dim=-1)
    sin = (torch.linalg.vector_norm(skew, dim=-1) / 2).clamp(0.0, 1.0)
    return torch.atan2(sin, cos)


def _stats(x: torch.Tensor) -> tuple[float, float]:
    return (float(x.mean()), float(x.max())) if x.numel() else (0.0, 0.0)


def evaluate(
    pred_pose: Any,
    gt_pose: Any,
    model: BodyModel,
    status: Any | None = None,
    pck_threshold: float = 0.05,
) -> dict[str, Any]:
    """All error metrics of a tracked sequence, as a JSON-serialisable dict.

    Args:
        pred_pose: ``(T, D)`` tracked poses (numpy or torch).
        gt_pose: ``(T, D)`` ground-truth poses.
        model: the body model both poses belong to (``D = model.num_dofs``).
        status: ``(T,)`` per-frame tracker status (0 ok, 1 lost), or ``None`` (no frame lost).
        pck_threshold: PCK distance threshold, metres.

    Returns:
        A dict (mm and degrees) with ``frames``, ``joint_names``, ``mpjpe_mm``, ``mpjpe_max_mm``,
        ``mpjpe_per_joint_mm {joint: mean}``, ``mpjpe_per_frame_mm [T]``, ``pck50`` (fraction of joint-frames
        with error below ``pck_threshold``; its threshold is ``pck_threshold_mm``), ``angle_rmse_deg`` and
        ``angle_rmse_per_dof_deg {dof: rmse}`` over the non-root DOFs (0 and ``{}`` for a body without
        joints), ``root_rot_error_deg`` / ``root_rot_error_max_deg`` / ``root_rot_error_per_frame_deg`` and
        ``root_trans_error_mm`` / ``root_trans_error_max_mm`` (0 for a fixed root), ``segment_trans_error_mm``
        and ``segment_rot_error_deg {segment: mean}``, ``segment_trans_error_max_mm`` and
        ``segment_rot_error_max_deg {segment: max}`` (segment frame origins and orientations, over the frames),
        ``seg_trans_mean_mm``, ``seg_trans_max_mm``, ``seg_rot_mean_deg``, ``seg_rot_max_deg``,
        ``frames_lost`` and ``lost_frames`` (indices) and ``status [T]``. Joint metrics use
        ``model.skeleton.point_names`` (the 14 evaluation joints of the suit).

    Raises:
        SuitTrackError: poses of different lengths, the wrong ``D``, non-finite values, or a bad ``status``.
    """
    pred, gt, st = _checked(pred_pose, gt_pose, model, status)
    if not pck_threshold > 0:
        raise SuitTrackError(f"evaluate: pck_threshold: expected > 0 metres, got {pck_threshold}")
    sk = model.skeleton
    out: dict[str, Any] = {"frames": int(pred.shape[0])}
    out.update(_joint_metrics(sk, pred, gt, pck_threshold))
    out.update(_angle_metrics(sk, pred, gt))
    out.update(_root_metrics(sk, pred, gt))
    out.update(_segment_metrics(sk, pred, gt))
    lost = [int(i) for i in np.flatnonzero(st != STATUS_OK)]
    out.update(status=[int(s) for s in st], lost_frames=lost, frames_lost=len(lost))
    return out


def _checked(
    pred_pose: Any, gt_pose: Any, model: BodyModel, status: Any | None
) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
    """:func:`evaluate`'s inputs checked: ``pred (T, D)``, ``gt (T, D)`` float64 and ``status (T,)`` int64."""
    pred = _as_tensor(pred_pose, "pred_pose")
    gt = _as_tensor(gt_pose, "gt_pose")
    D = model.skeleton.num_dofs
    for name, p in (("pred_pose", pred), ("gt_pose", gt)):
        if p.ndim != 2 or p.shape[1] != D:
            raise SuitTrackError(
                f"evaluate: {name}: expected shape (T, {D}) for body {model.name!r}, got {tuple(p.shape)}"
            )
        if not torch.isfinite(p).all():
            raise SuitTrackError(f"evaluate: {name}: contains NaN or infinite values")
    if pred.shape[0] != gt.shape[0]:
        raise SuitTrackError(f"evaluate: pred_pose and gt_pose lengths differ: {pred.shape[0]} vs {gt.shape[0]} frames")
    T = pred.shape[0]
    if T == 0:
        raise SuitTrackError("evaluate: expected at least one frame, got 0")
    if status is None:
        return pred, gt, np.zeros(T, dtype=np.int64)
    st = np.asarray(status.detach().cpu() if isinstance(status, torch.Tensor) else status)
    if st.shape != (T,):
        raise SuitTrackError(f"evaluate: status: expected shape ({T},), got {tuple(st.shape)}")
    return pred, gt, st.astype(np.int64)


def _joint_metrics(sk: Skeleton, pred: torch.Tensor, gt: torch.Tensor, pck_threshold: float) -> dict[str, Any]:
    """MPJPE (mean, max, per joint, per frame) and PCK of the evaluation joints, mm; ``pred, gt (T, D)``."""
    names = sk.point_names
    out: dict[str, Any] = {"joint_names": list(names)}
    if names:
        err = mpjpe(sk.point_positions(pred), sk.point_positions(gt))  # (T, J)
        out["mpjpe_mm"], out["mpjpe_max_mm"] = (v * 1e3 for v in _stats(err))
        out["mpjpe_per_joint_mm"] = {n: float(e) * 1e3 for n, e in zip(names, err.mean(dim=0))}
        out["mpjpe_per_frame_mm"] = (err.mean(dim=1) * 1e3).tolist()
        out["pck50"] = float((err < pck_threshold).double().mean())
    else:
        T = pred.shape[0]
        out.update(mpjpe_mm=0.0, mpjpe_max_mm=0.0, mpjpe_per_joint_mm={}, mpjpe_per_frame_mm=[0.0] * T, pck50=1.0)
    out["pck_threshold_mm"] = float(pck_threshold) * 1e3
    return out


def _angle_metrics(sk: Skeleton, pred: torch.Tensor, gt: torch.Tensor) -> dict[str, Any]:
    """RMSE of the non-root joint angles (wrapped differences), degrees, overall and per DOF; ``(T, D)`` poses."""
    dof_names = sk.dof_names
    idx = [i for i, n in enumerate(dof_names) if not n.startswith("root_")]
    if not idx:
        return {"angle_rmse_deg": 0.0, "angle_rmse_per_dof_deg": {}}
    d = pred[:, idx] - gt[:, idx]
    d = torch.atan2(torch.sin(d), torch.cos(d))
    per_dof = torch.sqrt((d**2).mean(dim=0))
    return {
        "angle_rmse_deg": math.degrees(float(torch.sqrt((d**2).mean()))),
        "angle_rmse_per_dof_deg": {dof_names[i]: math.degrees(float(r)) for i, r in zip(idx, per_dof)},
    }


def _root_metrics(sk: Skeleton, pred: torch.Tensor, gt: torch.Tensor) -> dict[str, Any]:
    """The root's rotation (degrees: mean, max, per frame) and translation (mm: mean, max) errors; 0 when fixed."""
    T = pred.shape[0]
    if sk.root_dof == 6:
        rot = geodesic_angle(rotvec_to_rotmat(pred[:, 3:6]), rotvec_to_rotmat(gt[:, 3:6]))
        trans = torch.linalg.vector_norm(pred[:, 0:3] - gt[:, 0:3], dim=-1)
    else:
        rot = trans = torch.zeros(T, dtype=torch.float64)
    out: dict[str, Any] = {}
    mean, mx = _stats(rot)
    out["root_rot_error_deg"], out["root_rot_error_max_deg"] = math.degrees(mean), math.degrees(mx)
    out["root_rot_error_per_frame_deg"] = torch.rad2deg(rot).tolist()
    mean, mx = _stats(trans)
    out["root_trans_error_mm"], out["root_trans_error_max_mm"] = mean * 1e3, mx * 1e3
    return out


def _segment_metrics(sk: Skeleton, pred: torch.Tensor, gt: torch.Tensor) -> dict[str, Any]:
    """Each segment frame's origin (mm) and orientation (degrees) errors, mean and max over the frames."""
    Fp, Fg = sk.segment_transforms(pred), sk.segment_transforms(gt)  # (T, S, 4, 4)
    seg_t = torch.linalg.vector_norm(Fp[..., :3, 3] - Fg[..., :3, 3], dim=-1)  # (T, S)
    seg_r = geodesic_angle(Fp[..., :3, :3], Fg[..., :3, :3])  # (T, S)
    segs = sk.segment_names
    out: dict[str, Any] = {
        "segment_trans_error_mm": {s: float(e) * 1e3 for s, e in zip(segs, seg_t.mean(dim=0))},
        "segment_rot_error_deg": {s: math.degrees(float(e)) for s, e in zip(segs, seg_r.mean(dim=0))},
        "segment_trans_error_max_mm": {s: float(e) * 1e3 for s, e in zip(segs, seg_t.amax(dim=0))},
        "segment_rot_error_max_deg": {s: math.degrees(float(e)) for s, e in zip(segs, seg_r.amax(dim=0))},
    }
    mean, mx = _stats(seg_t)
    out["seg_trans_mean_mm"], out["seg_trans_max_mm"] = mean * 1e3, mx * 1e3
    mean, mx = _stats(seg_r)
    out["seg_rot_mean_deg"], out["seg_rot_max_deg"] = math.degrees(mean), math.degrees(mx)
    return out
