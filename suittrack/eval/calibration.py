"""A calibration against the true rig: focal lengths, principal points, camera centres and orientations.

Two calibrations of one rig may differ by the choice of world frame (camera 0's, or a floor board's). With
``align=True`` the estimate is first moved by the rigid transform (no scale: the board's size fixes it) that best
maps its camera centres onto the true ones (Kabsch; with fewer than three cameras, the one that maps camera 0's pose
onto the truth), so that what is compared is the rig's shape; with ``align=False`` in the frames as they are.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = ["CalibrationErrors", "compare_calibrations", "rigid_alignment"]


@dataclass
class CalibrationErrors:
    """Per camera (``(V,)`` arrays, camera order of the truth).

    Attributes:
        names: the cameras; focal_pct: ``max(|fx - fx*| / fx*, |fy - fy*| / fy*)`` in percent;
        principal_px: distance of the principal point from the truth, pixels; centre_mm: camera centre error, mm;
        rotation_deg: angle of ``R R*^T``, degrees; aligned: whether the estimate was aligned first.
    """

    names: list[str]
    focal_pct: np.ndarray
    principal_px: np.ndarray
    centre_mm: np.ndarray
    rotation_deg: np.ndarray
    aligned: bool

    def worst(self) -> dict[str, float]:
        """The largest error of each kind over the cameras."""
        return {
            "focal_pct": float(self.focal_pct.max()),
            "principal_px": float(self.principal_px.max()),
            "centre_mm": float(self.centre_mm.max()),
            "rotation_deg": float(self.rotation_deg.max()),
        }

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}


def rigid_alignment(est_centres: np.ndarray, true_centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation and translation ``(Q (3, 3), s (3,))`` minimising ``sum |Q c + s - c*|^2`` (Kabsch).

    Args:
        est_centres, true_centres: ``(V, 3)``, ``V >= 3``.
    """
    a, b = est_centres - est_centres.mean(0), true_centres - true_centres.mean(0)
    U, _, Vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    Q = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return Q, true_centres.mean(0) - Q @ est_centres.mean(0)


def compare_calibrations(est: Cameras, truth: Cameras, align: bool = True) -> CalibrationErrors:
    """Errors of ``est`` against ``truth`` (module docstring); cameras are matched by name.

    Raises:
        SuitTrackError: a camera of the truth missing from the estimate.
    """
    missing = [n for n in truth.names if n not in est.names]
    if missing:
        raise SuitTrackError(f"compare_calibrations: the estimate has no camera {missing}")
    idx = [est.names.index(n) for n in truth.names]
    K, R = est.K.double().numpy()[idx], est.R.double().numpy()[idx]
    C = est.centers.double().numpy()[idx]
    Kt, Rt, Ct = truth.K.double().numpy(), truth.R.double().numpy(), truth.centers.double().numpy()
    if align:
        if len(idx) >= 3:
            Q, s = rigid_alignment(C, Ct)
        else:  # world_true = Q world_est + s, from camera 0: R_est = R_true Q
            Q = Rt[0].T @ R[0]
            s = Ct[0] - Q @ C[0]
        C = C @ Q.T + s
        R = R @ Q.T
    focal = np.maximum(np.abs(K[:, 0, 0] / Kt[:, 0, 0] - 1), np.abs(K[:, 1, 1] / Kt[:, 1, 1] - 1)) * 100
    pp = np.linalg.norm(K[:, :2, 2] - Kt[:, :2, 2], axis=1)
    angle = Rotation.from_matrix(R @ Rt.transpose(0, 2, 1)).magnitude()  # orthonormalised: exact near 0
    return CalibrationErrors(
        list(truth.names), focal, pp, np.linalg.norm(C - Ct, axis=1) * 1e3, np.degrees(angle), align
    )
