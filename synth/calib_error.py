"""A calibration as wrong as a real one: the cameras written to a dataset are perturbed so that the true 3-D points
reproject against them with a given RMS error, while the images are rendered with the true cameras.

Each camera gets its own random perturbation of its focal length, principal point, rotation and translation
(``render.calib_error_px``; the distortion is kept). The direction in this 9-parameter space is drawn with each
parameter scaled to move the image by about one pixel (a rotation of ``1 / f`` radians, a translation of ``z / f``
metres at the points' median depth ``z``, a relative focal change of ``1 / r`` at their median distance ``r`` from the
principal point, one pixel of principal point), then its length is solved for so that the camera's RMS reprojection
error over the points it sees equals the asked value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import rotvec_to_rotmat

__all__ = ["CalibrationError", "perturb_calibration", "reprojection_rms"]


@dataclass
class CalibrationError:
    """What :func:`perturb_calibration` did, per camera.

    Attributes:
        rms_px: ``(V,)`` RMS reprojection error of the points against the perturbed camera, pixels.
        focal_pct: ``(V,)`` relative focal change, percent.
        principal_px: ``(V, 2)`` principal point shift, pixels.
        rotation_deg: ``(V,)`` rotation angle of the perturbation, degrees.
        translation_mm: ``(V,)`` length of the translation change, millimetres.
        points: ``(V,)`` points that camera sees (in front of it, inside its image).
    """

    rms_px: np.ndarray
    focal_pct: np.ndarray
    principal_px: np.ndarray
    rotation_deg: np.ndarray
    translation_mm: np.ndarray
    points: np.ndarray

    def summary(self, names: list[str]) -> dict:
        """The ``meta.json`` entry, per camera name."""
        return {
            name: {
                "rms_px": round(float(self.rms_px[v]), 4),
                "focal_pct": round(float(self.focal_pct[v]), 4),
                "principal_px": [round(float(x), 3) for x in self.principal_px[v]],
                "rotation_deg": round(float(self.rotation_deg[v]), 5),
                "translation_mm": round(float(self.translation_mm[v]), 3),
                "points": int(self.points[v]),
            }
            for v, name in enumerate(names)
        }


def reprojection_rms(true: Cameras, written: Cameras, points: torch.Tensor) -> np.ndarray:
    """Per camera, the RMS distance between the projections of ``points (N, 3)`` through the true and the written
    cameras, over the points the true camera sees (in front, inside the image): ``(V,)`` pixels (NaN: none seen)."""
    points = points.to(true.K.dtype)
    pix, depth = true.project(points)  # (V, N, 2), (V, N)
    pix_w, _ = written.to(dtype=true.K.dtype).project(points)
    seen = (depth > 0) & true.in_image(pix)
    err = ((pix_w - pix).norm(dim=-1) ** 2 * seen).sum(-1) / seen.sum(-1)
    return err.sqrt().numpy()


def _apply(cams: Cameras, v: int, x: np.ndarray) -> Cameras:
    """Camera ``v`` of ``cams`` changed by ``x = (dfocal_rel, dcx, dcy, rotvec (3), dt (3))``."""
    K, R, t = cams.K.clone(), cams.R.clone(), cams.t.clone()
    K[v, 0, 0] *= 1 + x[0]
    K[v, 1, 1] *= 1 + x[0]
    K[v, 0, 2] += x[1]
    K[v, 1, 2] += x[2]
    R[v] = rotvec_to_rotmat(torch.as_tensor(x[3:6], dtype=R.dtype)) @ R[v]
    t[v] += torch.as_tensor(x[6:9], dtype=t.dtype)
    return Cameras(list(cams.names), K, cams.dist.clone(), R, t, cams.sizes.clone(), dict(cams.metadata), cams.fisheye)


def perturb_calibration(
    cameras: Cameras, points: np.ndarray, rms_px: float, seed: int
) -> tuple[Cameras, CalibrationError]:
    """Perturb every camera so that ``points`` reproject with ``rms_px`` RMS against it (module docstring).

    Args:
        cameras: the true rig (``V`` cameras).
        points: ``(N, 3)`` true world points (e.g. the rendered crosses over the sequence).
        rms_px: the RMS reprojection error asked for, pixels (> 0).
        seed: seeds the perturbation directions.

    Returns:
        The perturbed rig (float64) and what was done.
    """
    true = cameras.to(dtype=torch.float64)
    pts = torch.as_tensor(np.asarray(points, float)).reshape(-1, 3)
    rng = np.random.default_rng([seed, 6])
    out, rms, steps, seen_n = true, np.zeros(len(true)), np.zeros((len(true), 9)), np.zeros(len(true), int)
    for v in range(len(true)):
        one = true.select([v])
        pix, depth = one.project(pts)
        seen = ((depth > 0) & one.in_image(pix))[0]
        seen_n[v] = int(seen.sum())
        if seen_n[v] == 0:
            continue
        f = float(true.K[v, 0, 0])
        z = float(depth[0, seen].median())
        r = float((pix[0, seen] - true.K[v, :2, 2]).norm(dim=-1).median()) + 1.0
        scale = np.array([1 / r, 1, 1, 1 / f, 1 / f, 1 / f, z / f, z / f, z / f])
        direction = rng.standard_normal(9) * scale
        s = 1.0
        for _ in range(12):  # the error is nearly linear in s: a fixed point s <- s target / rms(s)
            got = reprojection_rms(one, _apply(one, 0, s * direction), pts)[0]
            if abs(got - rms_px) <= 1e-4 * rms_px:
                break
            s *= rms_px / got
        steps[v] = s * direction
        out = _apply(out, v, steps[v])
    rms = reprojection_rms(true, out, pts)
    report = CalibrationError(
        rms_px=rms,
        focal_pct=100 * steps[:, 0],
        principal_px=steps[:, 1:3],
        rotation_deg=np.degrees(np.linalg.norm(steps[:, 3:6], axis=1)),
        translation_mm=1000 * np.linalg.norm(steps[:, 6:9], axis=1),
        points=seen_n,
    )
    return out, report
