"""Bundle adjustment of a rig over the board poses, as anipose's: every camera's pose (camera 0 fixed, the gauge)
and optionally its intrinsics, and every frame's board pose, refined together with a robust loss on the pixel
residuals of every detected corner.

Two solvers of the same problem (``BundleConfig.solver``): ``schur`` (the default), Levenberg-Marquardt on the
camera x frame block structure through the Schur complement (:mod:`suittrack.calibrate.schur`), and ``scipy``,
anipose's own: ``scipy.optimize.least_squares`` (trust-region reflective, LSMR on the sparse Jacobian, finite
differences grouped by its sparsity pattern). They reach the same minimum; LSMR needs thousands of inner iterations
on this badly conditioned problem once the intrinsics are free (measured: 9.5 s with fixed intrinsics on 60
frames of 5 cameras; more than 10 minutes with them free), the Schur solver takes seconds.

Parameters: per camera ``rvec (3), t (3)`` (world = the common frame to camera), then per camera the intrinsics
the per-camera calibration left free, of ``fx, fy, cx, cy, k1, k2, p1, p2, k3`` (``BundleConfig.intrinsics``), then
per frame the board's ``rvec (3), t (3)`` (board to common frame). Two passes: the second leaves out the corners
whose residual exceeded ``outlier_px`` in the first.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix, csc_matrix
from scipy.spatial.transform import Rotation

from suittrack.calibrate.schur import lm_schur
from suittrack.errors import SuitTrackError

__all__ = ["INTRINSIC_SLOTS", "BundleConfig", "BundleResult", "Observations", "bundle_adjust", "project"]


INTRINSIC_SLOTS = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
"""The intrinsics a camera may refine, in their order in the parameter vector."""
_K_SLOTS = {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}


@dataclass
class BundleConfig:
    """Options of the bundle adjustment.

    Attributes:
        intrinsics: refine every camera's focal lengths, principal point and distortion too.
        loss: ``least_squares``'s robust loss (``linear``, ``huber``, ``soft_l1``, ``cauchy``, ``arctan``);
            f_scale_px: the residual (pixels) where it departs from least squares.
        outlier_px: corners off by more than this after the first pass are left out of the second.
        max_frames: at most this many frames (evenly spread over those with the board) enter.
        max_nfev: most function evaluations per pass of the ``scipy`` solver (``None``: scipy's default).
        solver: ``schur`` or ``scipy`` (module docstring); max_iter: most iterations per pass of ``schur``.
    """

    intrinsics: bool = True
    loss: str = "soft_l1"
    f_scale_px: float = 1.0
    outlier_px: float = 2.0
    max_frames: int = 1000
    max_nfev: int | None = None
    solver: str = "schur"
    max_iter: int = 100

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> BundleConfig:
        """From a (Hydra) mapping; unknown keys and bad values are one error naming the key."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"bundle: unknown option(s) {unknown}; expected some of {sorted(names)}")
        out = cls(**cfg)
        if out.loss not in ("linear", "huber", "soft_l1", "cauchy", "arctan"):
            raise SuitTrackError(f"bundle.loss: expected linear, huber, soft_l1, cauchy or arctan, got {out.loss!r}")
        if out.solver not in ("schur", "scipy"):
            raise SuitTrackError(f"bundle.solver: expected schur or scipy, got {out.solver!r}")
        if not out.f_scale_px > 0 or not out.outlier_px > 0 or out.max_frames < 1:
            raise SuitTrackError("bundle: f_scale_px and outlier_px must be > 0 and max_frames >= 1")
        return out


@dataclass
class Observations:
    """Every detected corner: ``cam (M,)``, ``frame (M,)`` (an index into the bundle's frames), ``point (M, 3)``
    its board coordinates, ``pixel (M, 2)`` where it was detected."""

    cam: np.ndarray
    frame: np.ndarray
    point: np.ndarray
    pixel: np.ndarray

    def subset(self, keep: np.ndarray) -> Observations:
        """The observations where ``keep (M,)`` is true."""
        return Observations(self.cam[keep], self.frame[keep], self.point[keep], self.pixel[keep])


@dataclass
class BundleResult:
    """The refined rig and board poses.

    Attributes:
        K: ``(V, 3, 3)``; dist: ``(V, 5)``; R: ``(V, 3, 3)``, t: ``(V, 3)`` common frame to camera.
        board_R: ``(F, 3, 3)``, board_t: ``(F, 3)`` board to common frame, one per frame of ``frames``.
        residual_px: ``(M,)`` each observation's reprojection error (pixels) after the second pass;
        inlier: ``(M,)`` bool, the observations the second pass used; observations: those ``M``.
        seconds: wall time; nfev: function evaluations of both passes.
    """

    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    board_R: np.ndarray
    board_t: np.ndarray
    frames: list[int]
    residual_px: np.ndarray
    inlier: np.ndarray
    observations: Observations
    seconds: float
    nfev: int

    def camera_errors(self) -> np.ndarray:
        """``(V,)`` RMS reprojection error of each camera's inlier corners, pixels."""
        v = len(self.K)
        out = np.zeros(v)
        for c in range(v):
            sel = (self.observations.cam == c) & self.inlier
            out[c] = float(np.sqrt((self.residual_px[sel] ** 2).mean())) if sel.any() else float("nan")
        return out


def project(points: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """OpenCV's pinhole projection, one camera per point (``cv2.projectPoints`` vectorised over cameras).

    Args:
        points: ``(M, 3)``; R: ``(M, 3, 3)``; t: ``(M, 3)``; K: ``(M, 3, 3)``; dist: ``(M, 5)``.

    Returns:
        ``(M, 2)`` pixels.
    """
    xc = np.einsum("mij,mj->mi", R, points) + t
    x, y = xc[:, 0] / xc[:, 2], xc[:, 1] / xc[:, 2]
    k1, k2, p1, p2, k3 = dist.T
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([K[:, 0, 0] * xd + K[:, 0, 1] * yd + K[:, 0, 2], K[:, 1, 1] * yd + K[:, 1, 2]], 1)


class _Layout:
    """Where each parameter sits in the vector (module docstring)."""

    def __init__(self, v: int, f: int, slots: list[str]) -> None:
        self.v, self.f, self.slots, self.n_intr = v, f, list(slots), len(slots)
        n_intr = self.n_intr
        self.ext = 0
        self.intr = 6 * v
        self.board = self.intr + n_intr * v
        self.size = self.board + 6 * f

    def unpack(self, x: np.ndarray, K0: np.ndarray, dist0: np.ndarray) -> tuple[np.ndarray, ...]:
        ext = x[: self.intr].reshape(self.v, 6)
        K, dist = K0.copy(), dist0.copy()
        if self.n_intr:
            p = x[self.intr : self.board].reshape(self.v, self.n_intr)
            for k, name in enumerate(self.slots):
                if name in _K_SLOTS:
                    K[:, _K_SLOTS[name][0], _K_SLOTS[name][1]] = p[:, k]
                else:
                    dist[:, INTRINSIC_SLOTS.index(name) - 4] = p[:, k]
        brd = x[self.board :].reshape(self.f, 6)
        return (
            Rotation.from_rotvec(ext[:, :3]).as_matrix(),
            ext[:, 3:],
            K,
            dist,
            Rotation.from_rotvec(brd[:, :3]).as_matrix(),
            brd[:, 3:],
        )


def _residuals(x: np.ndarray, lay: _Layout, obs: Observations, K0: np.ndarray, dist0: np.ndarray) -> np.ndarray:
    R, t, K, dist, bR, bt = lay.unpack(x, K0, dist0)
    common = np.einsum("mij,mj->mi", bR[obs.frame], obs.point) + bt[obs.frame]
    c = obs.cam
    return (project(common, R[c], t[c], K[c], dist[c]) - obs.pixel).ravel()


def _sparsity(lay: _Layout, obs: Observations) -> csc_matrix:
    """Which parameters each residual depends on: its camera's pose and intrinsics, its frame's board pose."""
    m = len(obs.cam)
    cols = [lay.ext + 6 * obs.cam[:, None] + np.arange(6), lay.board + 6 * obs.frame[:, None] + np.arange(6)]
    if lay.n_intr:
        cols.append(lay.intr + lay.n_intr * obs.cam[:, None] + np.arange(lay.n_intr))
    per_obs = np.concatenate(cols, 1)  # (M, 12 + n_intr)
    rows = np.repeat(np.arange(2 * m), per_obs.shape[1]).reshape(2 * m, -1)
    cols_2 = np.repeat(per_obs, 2, axis=0)
    return coo_matrix((np.ones(rows.size, np.int8), (rows.ravel(), cols_2.ravel())), shape=(2 * m, lay.size)).tocsc()


def _solve(
    x0: np.ndarray, lay: _Layout, obs: Observations, K0: np.ndarray, dist0: np.ndarray, cfg: BundleConfig
) -> Any:
    fixed = np.zeros(lay.size, bool)
    fixed[:6] = True  # camera 0
    free = ~fixed

    def fun(xf: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = xf
        return _residuals(x, lay, obs, K0, dist0)

    if cfg.solver == "schur":
        cam_idx = np.concatenate(
            [
                6 * np.arange(lay.v)[:, None] + np.arange(6),
                lay.intr + lay.n_intr * np.arange(lay.v)[:, None] + np.arange(lay.n_intr),
            ],
            1,
        )
        frame_idx = lay.board + 6 * np.arange(lay.f)[:, None] + np.arange(6)
        out = lm_schur(
            lambda x: _residuals(x, lay, obs, K0, dist0).reshape(-1, 2),
            x0,
            cam_idx,
            frame_idx,
            obs.cam,
            obs.frame,
            fixed,
            cfg.loss,
            cfg.f_scale_px,
            cfg.max_iter,
        )
        return out.x, out.nfev
    sparsity = _sparsity(lay, obs)[:, free]  # camera 0's pose is the gauge, held fixed
    res = least_squares(
        fun,
        x0[free],
        jac_sparsity=sparsity,
        method="trf",
        tr_solver="lsmr",
        x_scale="jac",
        loss=cfg.loss,
        f_scale=cfg.f_scale_px,
        max_nfev=cfg.max_nfev,
    )
    x = x0.copy()
    x[free] = res.x
    return x, int(res.nfev)


def bundle_adjust(
    K: np.ndarray,
    dist: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    board_R: np.ndarray,
    board_t: np.ndarray,
    frames: list[int],
    obs: Observations,
    slots: list[str] | None = None,
    cfg: BundleConfig | None = None,
) -> BundleResult:
    """Refine cameras and board poses together (module docstring).

    Args:
        K: ``(V, 3, 3)``; dist: ``(V, 5)``; R: ``(V, 3, 3)``; t: ``(V, 3)``: the initial rig (camera 0 at the
            identity: the common frame is its own).
        board_R: ``(F, 3, 3)``; board_t: ``(F, 3)``: initial board poses of ``frames``.
        obs: the observations (``frame`` indexes ``frames``).
        slots: the intrinsics refined, some of :data:`INTRINSIC_SLOTS` (default all but ``k3``; none when
            ``cfg.intrinsics`` is false).
        cfg: options.

    Returns:
        :class:`BundleResult`.
    """
    cfg = cfg or BundleConfig()
    start = time.perf_counter()
    v, f = len(K), len(frames)
    slots = [s for s in INTRINSIC_SLOTS if s != "k3"] if slots is None else list(slots)
    lay = _Layout(v, f, slots if cfg.intrinsics else [])
    n_intr = lay.n_intr
    x0 = np.zeros(lay.size)
    x0[: lay.intr] = np.concatenate([Rotation.from_matrix(R).as_rotvec(), t], 1).ravel()
    if n_intr:
        x0[lay.intr : lay.board] = np.stack(
            [
                K[:, _K_SLOTS[n][0], _K_SLOTS[n][1]] if n in _K_SLOTS else dist[:, INTRINSIC_SLOTS.index(n) - 4]
                for n in lay.slots
            ],
            1,
        ).ravel()
    x0[lay.board :] = np.concatenate([Rotation.from_matrix(board_R).as_rotvec(), board_t], 1).ravel()
    x, nfev = _solve(x0, lay, obs, K, dist, cfg)
    err = np.linalg.norm(_residuals(x, lay, obs, K, dist).reshape(-1, 2), axis=1)
    inlier = err <= cfg.outlier_px
    if not inlier.all() and inlier.any():
        x, more = _solve(x, lay, obs.subset(inlier), K, dist, cfg)
        nfev += more
        err = np.linalg.norm(_residuals(x, lay, obs, K, dist).reshape(-1, 2), axis=1)
    Rr, tr, Kr, dr, bR, bt = lay.unpack(x, K, dist)
    return BundleResult(Kr, dr, Rr, tr, bR, bt, list(frames), err, inlier, obs, time.perf_counter() - start, nfev)
