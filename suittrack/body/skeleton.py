"""Kinematic trees of rigid segments and revolute joints, with product-of-exponentials kinematics (eq. 4).

Matrix convention: every transform is ``(*, 4, 4)`` and maps local coordinates to world coordinates.
All joint twists are defined once, in the *rest configuration* and in *rest-root coordinates* (the root
segment's frame at the rest pose, with its origin at the root joint); the tree's parts, :class:`Joint` and
:class:`Segment`, are :mod:`suittrack.body.joint` (re-exported here). For a segment ``s`` whose path from
the root crosses the revolute axes ``xi_1 .. xi_k`` (unit twists ``(-omega x q, omega)``), the chain transform

    C_s(pose) = G_root(pose) exp(theta_1 xi_1^) ... exp(theta_k xi_k^)

maps rest-root coordinates of a point on ``s`` to world coordinates; ``C_s @ frame_s`` is the segment's
local frame in the world. ``G_root`` is ``[rotvec_to_rotmat(pose[3:6]), pose[0:3]]`` for a 6-DOF root (so
``pose[0:3]`` is the world position of the root joint) or a fixed transform for a fixed root.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.joint import Joint, Segment
from suittrack.compiled.skeleton import apply_update_cpu, transforms_and_twists_cpu
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import make_transform, matvec, revolute_exp, rotmat_to_rotvec, rotvec_to_rotmat, se3_exp

__all__ = [
    "Joint",
    "Segment",
    "Skeleton",
    "ROOT_DOF_NAMES",
    "transform_local_points",
    "transform_local_normals",
    "point_jacobian",
]

ROOT_DOF_NAMES = ["root_tx", "root_ty", "root_tz", "root_rx", "root_ry", "root_rz"]


@dataclass
class Skeleton:
    """A kinematic tree; segments in topological order (the root first).

    Attributes:
        segments: the segments.
        root_dof: 6 (free root: translation then rotation vector lead the pose) or 0 (fixed root).
        root_transform: ``(4, 4)`` the root's world pose when ``root_dof == 0``.
        points: named points attached to segments, ``name -> (segment name, (3,) local coordinates)``;
            these are the evaluation joints of :meth:`point_positions`.
    """

    segments: list[Segment]
    root_dof: int = 6
    root_transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    points: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.segments:
            raise SuitTrackError("skeleton: expected at least one segment")
        if self.root_dof not in (0, 6):
            raise SuitTrackError(f"skeleton: root dof must be 6 or 0 (fixed), got {self.root_dof}")
        self.root_transform = np.asarray(self.root_transform, float).reshape(4, 4)
        names = [s.name for s in self.segments]
        if len(set(names)) != len(names):
            raise SuitTrackError(f"skeleton: segment names must be unique, got {names}")
        if self.segments[0].parent is not None or any(s.parent is None for s in self.segments[1:]):
            raise SuitTrackError("skeleton: exactly one root segment, listed first")
        seen: set[str] = set()
        for s in self.segments:
            if s.parent is not None and s.parent not in seen:
                raise SuitTrackError(f"skeleton: segment {s.name}: parent {s.parent!r} must be listed before it")
            if s.parent is not None and s.joint is None:
                raise SuitTrackError(f"skeleton: segment {s.name} needs a joint to its parent")
            seen.add(s.name)
        self.points = {k: (seg, np.asarray(p, float).reshape(3)) for k, (seg, p) in self.points.items()}
        for k, (seg, _) in self.points.items():
            if seg not in seen:
                raise SuitTrackError(f"skeleton: point {k} is attached to unknown segment {seg!r}")
        self._index = {n: i for i, n in enumerate(names)}
        # flat tables of the revolute axes: for each segment, (dof index, axis, centre) in chain order
        dof = self.root_dof
        self._dofs: list[list[int]] = []
        for s in self.segments:
            n_axes = 0 if s.joint is None else len(s.joint.axes)
            self._dofs.append(list(range(dof, dof + n_axes)))
            dof += n_axes
        self._num_dofs = dof
        self._cache: dict[tuple, dict[str, torch.Tensor]] = {}

    # ------------------------------------------------------------------ description
    @property
    def num_dofs(self) -> int:
        """``D``, the length of a pose vector."""
        return self._num_dofs

    @property
    def segment_names(self) -> list[str]:
        return [s.name for s in self.segments]

    @property
    def point_names(self) -> list[str]:
        return list(self.points)

    def segment_index(self, name: str) -> int:
        if name not in self._index:
            raise SuitTrackError(f"unknown segment {name!r}; segments are {self.segment_names}")
        return self._index[name]

    @property
    def dof_names(self) -> list[str]:
        names = list(ROOT_DOF_NAMES) if self.root_dof == 6 else []
        for s in self.segments:
            if s.joint is not None:
                names += s.joint.dof_names
        return names

    @property
    def limits(self) -> np.ndarray:
        """``(D, 2)`` lower and upper bounds; the root is unbounded."""
        rows = [np.full((self.root_dof, 2), [-np.inf, np.inf])]
        rows += [s.joint.limits for s in self.segments if s.joint is not None]
        return np.concatenate(rows, axis=0)

    def parent_index(self, i: int) -> int:
        """Index of segment ``i``'s parent, ``-1`` for the root."""
        p = self.segments[i].parent
        return -1 if p is None else self._index[p]

    def joint_dofs(self, i: int) -> list[int]:
        """The pose entries of segment ``i``'s joint, in its axes' order (none for the root segment)."""
        return list(self._dofs[i])

    def dof_segments(self) -> list[list[int]]:
        """For each pose entry, the indices of the segments it moves (root entries move all)."""
        moved: list[list[int]] = [list(range(len(self.segments))) for _ in range(self.root_dof)]
        for i in range(len(self.segments)):
            for _ in self._dofs[i]:
                subtree = [j for j in range(len(self.segments)) if self._is_descendant(j, i)]
                moved.append(subtree)
        return moved

    def _is_descendant(self, j: int, i: int) -> bool:
        while j != -1:
            if j == i:
                return True
            j = self.parent_index(j)
        return False

    def rest_pose(self, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None) -> torch.Tensor:
        """``(D,)`` zeros (the rest configuration with the root at the world origin)."""
        return torch.zeros(self.num_dofs, dtype=dtype, device=device)

    # ------------------------------------------------------------------ kinematics
    def _tensors(self, dtype: torch.dtype, device: torch.device) -> dict[str, torch.Tensor]:
        key = (dtype, str(device))
        if key not in self._cache:
            t = lambda a: torch.as_tensor(np.asarray(a, float), dtype=dtype, device=device)  # noqa: E731
            self._cache[key] = {
                "frames": t(np.stack([s.frame for s in self.segments])),
                "root": t(self.root_transform),
                "axes": t(
                    np.concatenate(
                        [np.reshape(s.joint.axes, (-1, 3)) for s in self.segments if s.joint is not None]
                        or [np.zeros((0, 3))]
                    )
                ),
                "centers": t(
                    np.concatenate(
                        [
                            np.tile(np.reshape(s.joint.center, (1, 3)), (len(s.joint.axes), 1))
                            for s in self.segments
                            if s.joint is not None
                        ]
                        or [np.zeros((0, 3))]
                    )
                ),
            }
        return self._cache[key]

    def check_pose(self, pose: torch.Tensor, name: str = "pose") -> None:
        """Raise :class:`SuitTrackError` unless ``pose`` is ``(*, D)`` and finite."""
        if pose.ndim < 1 or pose.shape[-1] != self.num_dofs:
            raise SuitTrackError(f"{name}: expected shape (*, {self.num_dofs}), got {tuple(pose.shape)}")
        if not torch.isfinite(pose).all():
            raise SuitTrackError(f"{name}: contains NaN or infinite values")

    def chain_transforms(self, pose: torch.Tensor) -> torch.Tensor:
        """Product-of-exponentials chain transforms ``C_s`` (module docstring).

        Args:
            pose: ``(*, D)``.

        Returns:
            ``(*, S, 4, 4)`` maps from rest-root coordinates of each segment's points to world coordinates.
        """
        return self._chain(pose, with_twists=False)[0]

    def chain_and_twists(self, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Chain transforms and the spatial (world-frame) twist of every pose-update coordinate (eq. 4).

        The update coordinates are those of :meth:`apply_update`: for a 6-DOF root, a left twist
        ``delta_xi = (v, omega)`` of the whole body (``G <- exp(delta_xi^) G``, eq. 3); then one angle per revolute
        axis. For axis ``k`` with unit twist ``xi_k`` and ``T_k`` the product of everything before its exponential
        in the chain (root included), the spatial twist is ``Ad_{T_k} xi_k``, so a world point ``X`` on a segment
        moved by that axis has ``dX/dtheta_k = v' + omega' x X``.

        Args:
            pose: ``(*, D)``.

        Returns:
            ``(*, S, 4, 4)`` chain transforms and ``(*, D, 6)`` spatial twists ``(v, omega)``.
        """
        return self._chain(pose, with_twists=True)

    def segment_transforms_and_twists(self, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`segment_transforms` and the twists of :meth:`chain_and_twists` from one pass over the chain.

        Returns:
            ``(*, S, 4, 4)`` world-from-local transforms and ``(*, D, 6)`` spatial twists.
        """
        if compiled.active(pose):
            self.check_pose(pose)
            F, tw = transforms_and_twists_cpu(self, pose.reshape(-1, self.num_dofs))
            return F.reshape(*pose.shape[:-1], *F.shape[1:]), tw.reshape(*pose.shape[:-1], *tw.shape[1:])
        chains, twists = self._chain(pose, with_twists=True)
        return chains @ self._tensors(pose.dtype, pose.device)["frames"], twists

    @overload
    def _chain(self, pose: torch.Tensor, with_twists: Literal[True]) -> tuple[torch.Tensor, torch.Tensor]: ...

    @overload
    def _chain(self, pose: torch.Tensor, with_twists: Literal[False]) -> tuple[torch.Tensor, None]: ...

    def _chain(self, pose: torch.Tensor, with_twists: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Chain transforms ``(*, S, 4, 4)`` and, with ``with_twists``, the spatial twists ``(*, D, 6)``.

        All revolute exponentials are computed in one batched call; the loop over the tree only multiplies.
        """
        self.check_pose(pose)
        tens = self._tensors(pose.dtype, pose.device)
        batch = pose.shape[:-1]
        if self.root_dof == 6:
            root = make_transform(rotvec_to_rotmat(pose[..., 3:6]), pose[..., 0:3])
        else:
            root = tens["root"].expand(*batch, 4, 4)
        num_axes = self._num_dofs - self.root_dof
        exps = revolute_exp(tens["axes"], tens["centers"], pose[..., self.root_dof :]).unbind(-3) if num_axes else ()
        before: list[torch.Tensor] = []  # the product of everything before each axis's exponential
        chains: list[torch.Tensor] = []
        for i, s in enumerate(self.segments):
            T = root if s.parent is None else chains[self._index[s.parent]]
            for d in self._dofs[i]:
                before.append(T)
                T = T @ exps[d - self.root_dof]
            chains.append(T)
        if not with_twists:
            return torch.stack(chains, dim=-3), None
        parts = []
        if self.root_dof == 6:
            parts.append(torch.eye(6, dtype=pose.dtype, device=pose.device).expand(*batch, 6, 6))
        if num_axes:
            pre = torch.stack(before, dim=-3)  # (*, A, 4, 4)
            omega = matvec(pre[..., :3, :3], tens["axes"])
            q = matvec(pre[..., :3, :3], tens["centers"]) + pre[..., :3, 3]
            parts.append(torch.cat([-torch.cross(omega, q, dim=-1), omega], dim=-1))
        return torch.stack(chains, dim=-3), torch.cat(parts, dim=-2)

    def dof_mask(self, device: torch.device | str | None = None) -> torch.Tensor:
        """``(S, D)`` bool: entry ``(s, d)`` is true when update coordinate ``d`` moves segment ``s``."""
        mask = torch.zeros(len(self.segments), self.num_dofs, dtype=torch.bool, device=device)
        for d, segs in enumerate(self.dof_segments()):
            mask[segs, d] = True
        return mask

    def apply_update(self, pose: torch.Tensor, delta: torch.Tensor, clamp: bool = True) -> torch.Tensor:
        """Apply update coordinates (see :meth:`chain_and_twists`) to a pose.

        Args:
            pose: ``(*, D)``.
            delta: ``(*, D)``; for a 6-DOF root ``delta[..., :6]`` is a left twist ``(v, omega)``.
            clamp: clip the joint angles to their limits.

        Returns:
            ``(*, D)`` the new pose.
        """
        if compiled.active(pose, delta) and pose.shape == delta.shape:
            return apply_update_cpu(
                self, pose.reshape(-1, self.num_dofs), delta.reshape(-1, self.num_dofs), clamp
            ).reshape(pose.shape)
        out = pose + delta
        if self.root_dof == 6:
            G = se3_exp(delta[..., :6]) @ make_transform(rotvec_to_rotmat(pose[..., 3:6]), pose[..., 0:3])
            out = torch.cat([G[..., :3, 3], rotmat_to_rotvec(G[..., :3, :3]), out[..., 6:]], dim=-1)
        if clamp:
            lim = torch.as_tensor(self.limits, dtype=pose.dtype, device=pose.device)
            out = torch.maximum(torch.minimum(out, lim[:, 1]), lim[:, 0])
        return out

    def segment_transforms(self, pose: torch.Tensor) -> torch.Tensor:
        """World poses of the segments' local frames.

        Args:
            pose: ``(*, D)``.

        Returns:
            ``(*, S, 4, 4)`` world-from-local transforms.
        """
        if compiled.active(pose):
            self.check_pose(pose)
            F = transforms_and_twists_cpu(self, pose.reshape(-1, self.num_dofs), twists=False)[0]
            return F.reshape(*pose.shape[:-1], *F.shape[1:])
        return self.chain_transforms(pose) @ self._tensors(pose.dtype, pose.device)["frames"]

    def point_positions(self, pose: torch.Tensor) -> torch.Tensor:
        """World positions of the named points (the evaluation joints).

        Args:
            pose: ``(*, D)``.

        Returns:
            ``(*, P, 3)`` in the order of :attr:`point_names`.
        """
        seg = torch.tensor([self._index[s] for s, _ in self.points.values()], device=pose.device)
        local = torch.as_tensor(np.stack([p for _, p in self.points.values()]), dtype=pose.dtype, device=pose.device)
        return transform_local_points(self.segment_transforms(pose), seg, local)


def point_jacobian(twists: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Jacobian of world points with respect to the update coordinates (eq. 4).

    Args:
        twists: ``(*, D, 6)`` spatial twists from :meth:`Skeleton.chain_and_twists`.
        points: ``(*, N, 3)`` world points.
        mask: ``(*, N, D)`` or ``(N, D)`` bool, which coordinates move each point's segment
            (``Skeleton.dof_mask()[segment]``).

    Returns:
        ``(*, N, 3, D)`` with column ``d`` equal to ``v'_d + omega'_d x X``.
    """
    v = twists[..., None, :, :3]  # (*, 1, D, 3)
    w = twists[..., None, :, 3:]
    x = points[..., :, None, :].expand(*w.shape[:-3], points.shape[-2], w.shape[-2], 3)
    cols = v + torch.cross(w.expand_as(x), x, dim=-1)  # (*, N, D, 3)
    return (cols * mask[..., None].to(cols.dtype)).transpose(-1, -2)


def transform_local_points(frames: torch.Tensor, segment: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """Map points given in their segments' local frames to the world.

    Args:
        frames: ``(*, S, 4, 4)`` world-from-local segment transforms.
        segment: ``(N,)`` segment index of each point (long).
        local: ``(N, 3)`` local coordinates.

    Returns:
        ``(*, N, 3)``.
    """
    T = frames[..., segment, :, :]  # (*, N, 4, 4)
    return matvec(T[..., :3, :3], local) + T[..., :3, 3]


def transform_local_normals(frames: torch.Tensor, segment: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """Rotate directions (normals, tangents) given in their segments' local frames into the world.

    Args:
        frames: ``(*, S, 4, 4)`` world-from-local segment transforms.
        segment: ``(N,)`` segment index of each direction (long).
        local: ``(N, 3)`` local directions.

    Returns:
        ``(*, N, 3)``.
    """
    return (frames[..., segment, :3, :3] @ local[..., None])[..., 0]
