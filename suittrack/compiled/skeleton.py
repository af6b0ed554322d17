"""Compiled CPU kernels of the kinematic chain (:class:`suittrack.body.skeleton.Skeleton`): the segment transforms
with the spatial twists (eq. 4), and the pose update with the root's left twist. The torch code runs dozens of
operations on ``4 x 4`` matrices per call, a few times per Gauss-Newton step; here each is one pass per item. Also
the difference of two poses in the update coordinates (the constant-velocity prediction)."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit

__all__ = ["chain_arrays", "transforms_and_twists_cpu", "apply_update_cpu", "pose_difference_cpu"]


@njit
def _coefficients(theta2):  # pragma: no cover - compiled
    """:func:`suittrack.geometry.se3._exp_coefficients` for one angle."""
    if theta2 < 1e-6:
        return 1 - theta2 / 6, 0.5 - theta2 / 24, 1.0 / 6 - theta2 / 120
    t = math.sqrt(theta2)
    return math.sin(t) / t, (1 - math.cos(t)) / theta2, (t - math.sin(t)) / (theta2 * t)


@njit
def _rotation(w0, w1, w2, a, b, R):  # pragma: no cover - compiled
    """``R = I + a K + b K^2`` with ``K = hat(w)``, written into ``R (3, 3)``."""
    K = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    K2 = K @ K
    for i in range(3):
        for j in range(3):
            R[i, j] = (1.0 if i == j else 0.0) + a * K[i, j] + b * K2[i, j]
    return K2


@njit
def _chain(
    pose, root6, root, axes, centers, parent, dof_start, dof_count, seg_frames, out, twists, want_twists
):  # pragma: no cover - compiled
    B, S = pose.shape[0], parent.shape[0]
    nroot = 6 if root6 else 0
    chains = np.empty((S, 4, 4))
    T = np.empty((4, 4))
    E = np.eye(4)
    R = np.empty((3, 3))
    for bi in range(B):
        if root6:
            a, b, _ = _coefficients(pose[bi, 3] ** 2 + pose[bi, 4] ** 2 + pose[bi, 5] ** 2)
            G = np.eye(4)
            _rotation(pose[bi, 3], pose[bi, 4], pose[bi, 5], a, b, R)
            for r in range(3):
                for k in range(3):
                    G[r, k] = R[r, k]
            G[0, 3], G[1, 3], G[2, 3] = pose[bi, 0], pose[bi, 1], pose[bi, 2]
            if want_twists:
                for d in range(6):
                    for k in range(6):
                        twists[bi, d, k] = 1.0 if d == k else 0.0
        else:
            G = root.astype(np.float64)
        for s in range(S):
            T[:, :] = G if parent[s] < 0 else chains[parent[s]]
            for d in range(dof_start[s], dof_start[s] + dof_count[s]):
                i = d - nroot
                w0, w1, w2 = axes[i, 0], axes[i, 1], axes[i, 2]
                cx, cy, cz = centers[i, 0], centers[i, 1], centers[i, 2]
                if want_twists:  # the axis moved by everything before it: (-omega x q, omega)
                    om = np.empty(3)
                    q = np.empty(3)
                    for r in range(3):
                        om[r] = T[r, 0] * w0 + T[r, 1] * w1 + T[r, 2] * w2
                        q[r] = T[r, 0] * cx + T[r, 1] * cy + T[r, 2] * cz + T[r, 3]
                    twists[bi, d, 0] = -(om[1] * q[2] - om[2] * q[1])
                    twists[bi, d, 1] = -(om[2] * q[0] - om[0] * q[2])
                    twists[bi, d, 2] = -(om[0] * q[1] - om[1] * q[0])
                    twists[bi, d, 3], twists[bi, d, 4], twists[bi, d, 5] = om[0], om[1], om[2]
                angle = pose[bi, d]
                _rotation(w0, w1, w2, math.sin(angle), 1 - math.cos(angle), R)
                for r in range(3):
                    for k in range(3):
                        E[r, k] = R[r, k]
                    E[r, 3] = (cx, cy, cz)[r] - (R[r, 0] * cx + R[r, 1] * cy + R[r, 2] * cz)
                T[:, :] = T @ E
            chains[s] = T
            out[bi, s] = T @ seg_frames[s]


def chain_arrays(skeleton) -> tuple:
    """The skeleton as :func:`_chain` reads it: ``(root6, root (4, 4), axes (A, 3), centers (A, 3), parents (S,),
    dof starts (S,), dof counts (S,), segment frames (S, 4, 4))``, float64 and int64."""
    tens = skeleton._tensors(torch.float64, torch.device("cpu"))
    S = len(skeleton.segments)
    starts = np.array([d[0] if d else 0 for d in skeleton._dofs], np.int64)
    counts = np.array([len(d) for d in skeleton._dofs], np.int64)
    parents = np.array([skeleton.parent_index(i) for i in range(S)], np.int64)
    return (
        skeleton.root_dof == 6,
        tens["root"].numpy(),
        np.ascontiguousarray(tens["axes"].numpy().reshape(-1, 3)),
        np.ascontiguousarray(tens["centers"].numpy().reshape(-1, 3)),
        parents,
        starts,
        counts,
        tens["frames"].numpy(),
    )


def transforms_and_twists_cpu(skeleton, pose: torch.Tensor, twists: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """:meth:`~suittrack.body.skeleton.Skeleton.segment_transforms_and_twists` for ``pose (B, D)``.

    Returns:
        ``(B, S, 4, 4)`` world-from-local transforms and ``(B, D, 6)`` spatial twists (empty without ``twists``).
    """
    B, S, D = pose.shape[0], len(skeleton.segments), skeleton.num_dofs
    out = np.empty((B, S, 4, 4))
    tw = np.empty((B, D if twists else 0, 6))
    _chain(np.ascontiguousarray(pose.detach().double().numpy()), *chain_arrays(skeleton), out, tw, twists)
    return torch.from_numpy(out).to(pose.dtype), torch.from_numpy(tw).to(pose.dtype)


@njit
def _rotvec(m):  # pragma: no cover - compiled
    """:func:`suittrack.geometry.se3.rotmat_to_rotvec` (Shepperd's quaternion) for one matrix."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    cands = np.array(
        [
            [1 + tr, m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]],
            [m[2, 1] - m[1, 2], 1 + m[0, 0] - m[1, 1] - m[2, 2], m[0, 1] + m[1, 0], m[0, 2] + m[2, 0]],
            [m[0, 2] - m[2, 0], m[0, 1] + m[1, 0], 1 - m[0, 0] + m[1, 1] - m[2, 2], m[1, 2] + m[2, 1]],
            [m[1, 0] - m[0, 1], m[0, 2] + m[2, 0], m[1, 2] + m[2, 1], 1 - m[0, 0] - m[1, 1] + m[2, 2]],
        ]
    )
    q = cands[np.argmax(np.array([tr, m[0, 0], m[1, 1], m[2, 2]]))]
    q = q / math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    if q[0] < 0:
        q = -q
    sin_half = math.sqrt(q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    if sin_half < 1e-6:
        scale = 2 / max(q[0], 1e-12)
    else:
        scale = 2 * math.atan2(sin_half, q[0]) / sin_half
    return q[1] * scale, q[2] * scale, q[3] * scale


@njit
def _update(pose, delta, root6, lo, hi, clamp, out):  # pragma: no cover - compiled
    R0 = np.empty((3, 3))
    Rd = np.empty((3, 3))
    for bi in range(pose.shape[0]):
        for d in range(pose.shape[1]):
            out[bi, d] = pose[bi, d] + delta[bi, d]
        if root6:
            w0, w1, w2 = delta[bi, 3], delta[bi, 4], delta[bi, 5]
            a, b, c = _coefficients(w0 * w0 + w1 * w1 + w2 * w2)
            _rotation(w0, w1, w2, a, b, Rd)
            V = np.empty((3, 3))
            _rotation(w0, w1, w2, b, c, V)
            v = V @ np.array([delta[bi, 0], delta[bi, 1], delta[bi, 2]])
            p = pose[bi]
            a0, b0, _ = _coefficients(p[3] ** 2 + p[4] ** 2 + p[5] ** 2)
            _rotation(p[3], p[4], p[5], a0, b0, R0)
            R = Rd @ R0
            t = Rd @ np.array([p[0], p[1], p[2]]) + v
            out[bi, 0], out[bi, 1], out[bi, 2] = t[0], t[1], t[2]
            out[bi, 3], out[bi, 4], out[bi, 5] = _rotvec(R)
        if clamp:
            for d in range(pose.shape[1]):
                out[bi, d] = max(min(out[bi, d], hi[d]), lo[d])


def apply_update_cpu(skeleton, pose: torch.Tensor, delta: torch.Tensor, clamp: bool = True) -> torch.Tensor:
    """:meth:`~suittrack.body.skeleton.Skeleton.apply_update` for ``pose, delta (B, D)`` -> ``(B, D)``."""
    lim = skeleton.limits
    out = np.empty(tuple(pose.shape))
    a = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    _update(
        a(pose),
        a(delta),
        skeleton.root_dof == 6,
        np.ascontiguousarray(lim[:, 0]),
        np.ascontiguousarray(lim[:, 1]),
        clamp,
        out,
    )
    return torch.from_numpy(out).to(pose.dtype)


@njit
def _difference(a, b, root6, out):  # pragma: no cover - compiled
    Ra = np.empty((3, 3))
    Rb = np.empty((3, 3))
    for bi in range(a.shape[0]):
        for d in range(a.shape[1]):
            out[bi, d] = b[bi, d] - a[bi, d]
        if not root6:
            continue
        for P, R in ((a[bi], Ra), (b[bi], Rb)):
            c0, c1, _ = _coefficients(P[3] ** 2 + P[4] ** 2 + P[5] ** 2)
            _rotation(P[3], P[4], P[5], c0, c1, R)
        R = Rb @ np.ascontiguousarray(Ra.T)  # G_b G_a^-1 = (R_b R_a^T, t_b - R_b R_a^T t_a)
        t = np.array([b[bi, 0], b[bi, 1], b[bi, 2]]) - R @ np.array([a[bi, 0], a[bi, 1], a[bi, 2]])
        w0, w1, w2 = _rotvec(R)
        theta2 = w0 * w0 + w1 * w1 + w2 * w2
        ca, cb, _ = _coefficients(theta2)
        K2 = _rotation(w0, w1, w2, 0.0, 0.0, np.empty((3, 3)))
        # V^-1 = I - K / 2 + (1 - a / (2 b)) / theta^2 K^2 (series near 0: 1 / 12 + theta^2 / 720)
        e = 1.0 / 12 + theta2 / 720 if theta2 < 1e-6 else (1 - ca / (2 * cb)) / theta2
        K = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
        v = (np.eye(3) - 0.5 * K + e * K2) @ t
        out[bi, 0], out[bi, 1], out[bi, 2] = v[0], v[1], v[2]
        out[bi, 3], out[bi, 4], out[bi, 5] = w0, w1, w2


def pose_difference_cpu(skeleton, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """:func:`suittrack.track.tracker.pose_difference` for ``a, b (B, D)`` -> ``(B, D)``."""
    out = np.empty(tuple(a.shape))
    f = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    _difference(f(a), f(b), skeleton.root_dof == 6, out)
    return torch.from_numpy(out).to(a.dtype)
