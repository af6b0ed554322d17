"""Our triangulation (N-view DLT + Gauss-Newton) against aniposelib's, and aniposelib reading our calibration TOML.

A six-camera ring, random points in front of it, projected by :meth:`Cameras.project` (lens distortion
included where asked), some observations dropped, a little pixel noise. aniposelib's ``triangulate`` imports
jax; where jax is not installed it runs under :func:`experiments.bench_triangulation.numpy_jax`.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("aniposelib")
from aniposelib.cameras import CameraGroup

from experiments.bench_triangulation import DISTORTION, numpy_jax
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized

TARGET = (0.0, 0.0, 1.0)


def _rig(distorted: bool) -> Cameras:
    """Six cameras, 3 m from the target, alternately low and high, float64.

    ``Cameras.ring`` is float32 and ``.to(float64)`` keeps its float32-rounded ``R`` (off a true rotation by
    ~1e-8, ~1e-5 px), so the rig is rebuilt in float64 from its rotation vectors, as the file stores it.
    """
    ring = Cameras.ring(6, 3.0, [0.8, 2.0], target=TARGET, image_size=(640, 480), hfov_deg=55.0)
    dist = np.tile(DISTORTION if distorted else np.zeros(5), (len(ring), 1))
    return Cameras.from_numpy(
        ring.names, ring.K.numpy(), dist, ring.rotvec.numpy(), ring.t.numpy(), ring.sizes.numpy(), dtype=torch.float64
    )


def _scene(cams: Cameras, sigma: float, n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``(n, 3)``, their pixels ``(n, V, 2)`` (NaN where dropped, noise ``sigma`` px) and mask ``(n, V)``."""
    rng = np.random.default_rng(seed)
    X = np.asarray(TARGET) + rng.uniform([-0.4, -0.4, -0.6], [0.4, 0.4, 0.6], (n, 3))
    pix, z = cams.project(torch.from_numpy(X))
    assert (z > 0).all()
    xy = pix.numpy().transpose(1, 0, 2) + rng.normal(0.0, sigma, (n, len(cams), 2))
    mask = rng.random((n, len(cams))) < 0.6
    mask[np.arange(n), rng.integers(0, len(cams), n)] = True  # at least two views per point
    mask[np.arange(n), (np.argmax(mask, axis=1) + 1 + rng.integers(0, len(cams) - 1, n)) % len(cams)] = True
    assert (mask.sum(axis=1) >= 2).all()
    return X, np.where(mask[..., None], xy, np.nan), mask


def _ours(cams: Cameras, xy: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Our DLT ``(P, 3)`` and DLT + Gauss-Newton ``(P, 3)`` points."""
    norm = np.full(xy.shape, np.nan)
    for v in range(len(cams)):
        norm[mask[:, v], v] = undistort_normalized(cams, v, xy[mask[:, v], v])
    dlt = triangulate_dlt(cams, norm, mask)
    return dlt, refine_points(cams, dlt, xy, mask)[0]


def _group(cams: Cameras, tmp_path: Path) -> CameraGroup:
    path = tmp_path / "calibration.toml"
    save_calibration(cams, path)
    return CameraGroup.load(str(path))


def assert_aniposelib_reads(path: Path, cams: Cameras) -> None:
    """aniposelib loads the calibration TOML ``path`` as the rig ``cams`` (float64) and projects points as we do
    (also used by tests/io/test_export.py on the exported TOML)."""
    group = CameraGroup.load(str(path))
    assert [c.get_name() for c in group.cameras] == cams.names
    for v, cam in enumerate(group.cameras):
        assert list(cam.get_size()) == cams.sizes[v].tolist()
        np.testing.assert_allclose(cam.get_camera_matrix(), cams.K[v].numpy(), atol=1e-12)
        np.testing.assert_allclose(cam.get_distortions(), cams.dist[v].numpy(), atol=1e-15)
        np.testing.assert_allclose(cam.get_extrinsics_mat()[:3, :3], cams.R[v].numpy(), atol=1e-12)
        np.testing.assert_allclose(cam.get_translation(), cams.t[v].numpy(), atol=1e-12)
    X, _, _ = _scene(cams, 0.0)
    theirs = group.project(X)  # (C, N, 2)
    ours, _ = cams.project(torch.from_numpy(X))
    back, _ = load_calibration(path, dtype=torch.float64).project(torch.from_numpy(X))
    assert np.abs(theirs - ours.numpy()).max() < 1e-6
    assert np.abs(theirs - back.numpy()).max() < 1e-6


@pytest.mark.parametrize("distorted", [False, True])
def test_aniposelib_loads_our_calibration_and_projects_identically(tmp_path, distorted):
    cams = _rig(distorted)
    save_calibration(cams, tmp_path / "calibration.toml")
    assert_aniposelib_reads(tmp_path / "calibration.toml", cams)


@pytest.mark.parametrize("distorted", [False, True])
def test_noise_free_points_are_recovered(tmp_path, distorted):
    cams = _rig(distorted)
    X, xy, mask = _scene(cams, 0.0)
    dlt, gn = _ours(cams, xy, mask)
    with numpy_jax():
        theirs = _group(cams, tmp_path).triangulate(xy.transpose(1, 0, 2).copy(), undistort=True)
    assert np.linalg.norm(dlt - X, axis=1).max() < 1e-6
    assert np.linalg.norm(gn - X, axis=1).max() < 1e-6
    assert np.linalg.norm(theirs - X, axis=1).max() < 1e-6


def test_ours_and_aniposelib_agree_with_noise(tmp_path, monkeypatch):
    # aniposelib's residual functions are numba jit(forceobj=True): the same Python code, after ~5 s of failed
    # nopython type inference; run them as plain Python
    for name in ("_error_fun_triangulation", "reprojection_error"):
        monkeypatch.setattr(CameraGroup, name, getattr(CameraGroup, name).py_func)
    cams = _rig(True)
    X, xy, mask = _scene(cams, 0.3, seed=1)
    dlt, gn = _ours(cams, xy, mask)
    group = _group(cams, tmp_path)
    points = xy.transpose(1, 0, 2).copy()  # (C, N, 2), NaN where unobserved
    with numpy_jax():
        linear = group.triangulate(points, undistort=True)
        with warnings.catch_warnings():  # numba object-mode fallbacks, the empty one-frame smoothness term
            warnings.simplefilter("ignore")
            optim = group.triangulate_optim(points[:, None]).reshape(-1, 3)  # (C, 1 frame, N, 2)
    # the same linear system; the undistorted coordinates differ a little (aniposelib: cv2.undistortPoints'
    # default 5 iterations, ours: 40 iterations to 1e-12), tens of nanometres here
    assert np.linalg.norm(linear - dlt, axis=1).max() < 1e-7
    # both minimise the reprojection error (aniposelib: soft-L1 with a 15 px scale, ftol 1e-3)
    assert np.linalg.norm(optim - gn, axis=1).max() < 1e-4
    err_gn = np.linalg.norm(group.reprojection_error(gn, points), axis=-1)
    err_optim = np.linalg.norm(group.reprojection_error(optim, points), axis=-1)
    assert np.nanmean(err_gn**2) <= np.nanmean(err_optim**2) + 1e-9
    # and the noise moves the points by the expected amount
    assert np.linalg.norm(gn - X, axis=1).max() < 5e-3
