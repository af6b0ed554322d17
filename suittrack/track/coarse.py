"""The coarse search: exhaustive multi-view template search around the prediction, before the fine rounds.

First the root's height (on a line from the last frame's height to the predicted one, ``+-coarse_vertical_m``), then
the root translation on a horizontal grid, then the yaw about the vertical and every joint angle in chain order;
each coordinate keeps the hypothesis whose summed grey ridge-mask response of the sites it moves, at their exact
projections in all usable views, is largest. A shift of one grid period fits one view but not the others, so the
multi-view score tells the periods apart where a local search cannot.

No forward kinematics per hypothesis: changing one coordinate by ``delta`` moves every point it moves by one rigid
motion of the world, ``exp(delta xi')`` with ``xi'`` that coordinate's spatial twist (eq. 4), a translation for the
root's position and a rotation about the vertical through the root for its yaw. The search therefore carries the
sites' world points and the spatial twists of the coordinates: a hypothesis is a rotation (or translation) of the
points it moves, and the winner is applied to those points and to the twists of the coordinates below it in the
chain. The result equals a search that recomputes the chain for every hypothesis (up to rounding).
"""

from __future__ import annotations

import math

import torch

from suittrack.body.skeleton import Skeleton
from suittrack.edges.kernels import orientation_index
from suittrack.edges.moving_edges import PaddedMaps, corner_kernels, mask_responses
from suittrack.geometry.camera import distort
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable, site_points

__all__ = ["coarse_search", "yaw_twist", "downstream_dofs"]


def yaw_twist(pose: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """Update coordinates rotating the body by each of ``angles (H,)`` about the vertical through its root position.

    Returns:
        ``(B, H, D)`` for ``pose (B, D)``.
    """
    omega = torch.zeros(len(angles), 3, dtype=pose.dtype, device=pose.device)
    omega[:, 2] = angles
    delta = torch.zeros(pose.shape[0], len(angles), pose.shape[1], dtype=pose.dtype, device=pose.device)
    delta[..., 3:6] = omega
    delta[..., 0:3] = -torch.cross(omega.expand(pose.shape[0], -1, -1), pose[:, None, 0:3].expand(-1, len(angles), -1), dim=-1)
    return delta


def downstream_dofs(skeleton: Skeleton, device: torch.device | str | None = None) -> torch.Tensor:
    """``(D, D)`` bool: entry ``(d, e)`` is true when revolute coordinate ``e`` comes after ``d`` in the chain and
    its axis is moved by ``d`` (so its spatial twist changes when ``d`` does)."""
    D, root = skeleton.num_dofs, skeleton.root_dof
    mask = skeleton.dof_mask(device)  # (S, D)
    owner = torch.zeros(D, dtype=torch.long, device=device)
    for s, dofs in enumerate(skeleton._dofs):
        owner[dofs] = s
    later = torch.arange(D, device=device)[None, :] > torch.arange(D, device=device)[:, None]
    down = later & mask[owner].T  # (d, e): e after d and e's segment moved by d
    down[:, :root] = False
    return down


def _rodrigues(omega: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotations by ``angle (*)`` about unit axes ``omega (*, 3)`` -> ``(*, 3, 3)``."""
    x, y, z = omega.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*omega.shape[:-1], 3, 3)
    s, c = torch.sin(angle)[..., None, None], torch.cos(angle)[..., None, None]
    return torch.eye(3, dtype=omega.dtype, device=omega.device) + s * K + (1 - c) * (K @ K)


class _Search:
    """The state of one coarse search: the sites' world points, their cameras and masks, the pose and the twists."""

    def __init__(self, skeleton: Skeleton, table: SiteTable, maps: PaddedMaps, sites: Sites, pose: torch.Tensor) -> None:
        self.sk, self.maps, self.sites, self.pose = skeleton, maps, sites, pose.clone()
        frames, self.twists = skeleton.segment_transforms_and_twists(pose)  # (B, S, 4, 4), (B, D, 6)
        self.X = site_points(frames, sites.b, sites.seg, sites.local)  # (M, 3)
        cams = table.cams
        self.R, self.t, self.K, self.dist = cams.R[sites.v], cams.t[sites.v], cams.K[sites.v], cams.dist[sites.v]
        tangent = torch.stack([sites.normal[:, 1], -sites.normal[:, 0]], -1)
        self.kernels = table.grey_bank[orientation_index(tangent, table.grey_bank.shape[0])]
        self.corners = corner_kernels(self.kernels)
        self.moves = table.dof_mask[sites.seg]  # (M, D)
        self.B = pose.shape[0]

    def _pixels(self, sel: torch.Tensor, Xh: torch.Tensor) -> torch.Tensor:
        """Projections ``(m, H, 2)`` of the points ``Xh (m, H, 3)`` of sites ``sel (m,)`` in their views."""
        xyz = (self.R[sel][:, None] @ Xh[..., None])[..., 0] + self.t[sel][:, None]
        xy = distort(xyz[..., :2] / xyz[..., 2:3], self.dist[sel])
        K = self.K[sel][:, None]
        u = K[..., 0, 0] * xy[..., 0] + K[..., 0, 1] * xy[..., 1] + K[..., 0, 2]
        return torch.stack([u, K[..., 1, 1] * xy[..., 1] + K[..., 1, 2]], dim=-1)

    def best(self, sel: torch.Tensor, Xh: torch.Tensor) -> torch.Tensor:
        """``(B,)`` the winning hypothesis of each item for the moved sites ``sel (m,)`` at ``Xh (m, H, 3)``; an item
        without a scored site keeps hypothesis ``H // 2``."""
        H = Xh.shape[1]
        if len(sel) == 0:
            return torch.full((self.B,), H // 2, dtype=torch.long, device=Xh.device)
        s = self.sites
        resp, inside = mask_responses(self.maps, s.image[sel], self._pixels(sel, Xh), self.kernels[sel], self.corners[sel])
        resp = torch.where(inside, resp, torch.zeros_like(resp))
        b = s.b[sel]
        score = torch.zeros(self.B, H, dtype=resp.dtype, device=resp.device).index_add_(0, b, resp)
        scored = torch.zeros(self.B, dtype=torch.bool, device=b.device).index_fill_(0, b, True)
        return torch.where(scored, score.argmax(dim=1), H // 2)

    def move(self, sel: torch.Tensor, R: torch.Tensor | None, p: torch.Tensor, down: torch.Tensor) -> None:
        """Apply the rigid motion ``X -> R X + p`` of each item (``R (B, 3, 3)`` or None, ``p (B, 3)``) to the
        sites ``sel`` and to the spatial twists of the coordinates ``down (D,)`` bool."""
        b = self.sites.b[sel]
        Xs = self.X[sel]
        self.X[sel] = (Xs if R is None else (R[b] @ Xs[..., None])[..., 0]) + p[b]
        if not bool(down.any()):
            return
        tw = self.twists[:, down]  # (B, k, 6)
        v, w = tw[..., :3], tw[..., 3:]
        if R is not None:
            v, w = (R[:, None] @ v[..., None])[..., 0], (R[:, None] @ w[..., None])[..., 0]
        self.twists[:, down] = torch.cat([v + torch.cross(p[:, None].expand_as(w), w, dim=-1), w], dim=-1)


def _translate(search: _Search, shifts: torch.Tensor, down: torch.Tensor) -> None:
    """Search the root's position over ``shifts (B, H, 3)`` (world translations) with every site moved."""
    sel = torch.arange(len(search.sites), device=shifts.device)
    b = search.sites.b
    best = search.best(sel, search.X[:, None, :] + shifts[b])
    p = shifts[torch.arange(search.B, device=shifts.device), best]
    search.pose[:, 0:3] = search.pose[:, 0:3] + p
    search.move(sel, None, p, down)


def _rotate(search: _Search, omega: torch.Tensor, centre: torch.Tensor, angles: torch.Tensor,
            sel: torch.Tensor, down: torch.Tensor) -> torch.Tensor:
    """Search rotations by ``angles (B, H)`` about the axes ``omega (B, 3)`` through ``centre (B, 3)`` of the
    sites ``sel``; returns the winning angle ``(B,)`` (applied to the points and twists, not to the pose)."""
    R = _rodrigues(omega[:, None].expand(-1, angles.shape[1], -1), angles)  # (B, H, 3, 3)
    b = search.sites.b[sel]
    rel = (search.X[sel] - centre[b])[:, None, :, None]  # (m, 1, 3, 1)
    Xh = (R[b] @ rel)[..., 0] + centre[b][:, None]
    best = search.best(sel, Xh)
    items = torch.arange(search.B, device=angles.device)
    Rb = R[items, best]
    search.move(sel, Rb, centre - (Rb @ centre[..., None])[..., 0], down)
    return angles[items, best]


def coarse_search(skeleton: Skeleton, table: SiteTable, maps: PaddedMaps, sites: Sites, pose: torch.Tensor,
                  cfg: TrackerConfig, last_height: torch.Tensor | None = None,
                  down: torch.Tensor | None = None) -> torch.Tensor:
    """The coarse search (module docstring) from ``pose (B, D)`` with ``sites`` selected there.

    Args:
        maps: the blurred grey maps the hypotheses are scored in.
        last_height: ``(B,)`` the root's height in the last frame (None: the predicted one).
        down: :func:`downstream_dofs` of the skeleton (computed where None).

    Returns:
        ``(B, D)`` the corrected pose.
    """
    sk = skeleton
    down = downstream_dofs(sk, pose.device) if down is None else down
    search = _Search(sk, table, maps, sites, pose)
    dtype, device = pose.dtype, pose.device
    every = torch.ones(sk.num_dofs, dtype=torch.bool, device=device)
    every[: sk.root_dof] = False
    if sk.root_dof == 6 and cfg.coarse_vertical_m > 0:
        z = search.pose[:, 2]
        last = z if last_height is None else last_height
        lo, hi = torch.minimum(z, last) - cfg.coarse_vertical_m, torch.maximum(z, last) + cfg.coarse_vertical_m
        n = max(2, int(math.ceil(float((hi - lo).max()) / (cfg.coarse_translation_step_m / 2))) + 1)
        u = torch.linspace(0, 1, n, dtype=dtype, device=device)
        shifts = torch.zeros(search.B, n, 3, dtype=dtype, device=device)
        shifts[..., 2] = lo[:, None] + (hi - lo)[:, None] * u - z[:, None]
        _translate(search, shifts, every)
    if sk.root_dof == 6:
        r, st = cfg.coarse_translation_m, cfg.coarse_translation_step_m
        steps = torch.arange(-r, r + 1e-9, st, dtype=dtype, device=device)
        dx, dy = torch.meshgrid(steps, steps, indexing="ij")
        shifts = torch.stack([dx.reshape(-1), dy.reshape(-1), torch.zeros_like(dx).reshape(-1)], -1)
        _translate(search, shifts.expand(search.B, -1, -1), every)
    a, st = math.radians(cfg.coarse_angle_deg), math.radians(cfg.coarse_angle_step_deg)
    deltas = torch.arange(-a, a + 1e-9, st, dtype=dtype, device=device)
    everyone = torch.arange(len(sites), device=device)
    if sk.root_dof == 6:  # yaw about the vertical through the root: a left rotation of the whole body
        up = torch.tensor([0.0, 0.0, 1.0], dtype=dtype, device=device).expand(search.B, 3)
        yaw = _rotate(search, up, search.pose[:, 0:3].clone(), deltas.expand(search.B, -1), everyone, every)
        search.pose = sk.apply_update(search.pose, _yaw_delta(search.pose, yaw))
    lim = torch.as_tensor(sk.limits, dtype=dtype, device=device)
    for d in range(sk.root_dof, sk.num_dofs):
        theta = search.pose[:, d]
        angles = (theta[:, None] + deltas).clamp(lim[d, 0], lim[d, 1]) - theta[:, None]  # (B, H)
        w, v = search.twists[:, d, 3:], search.twists[:, d, :3]
        centre = torch.cross(w, v, dim=-1)  # the point of the axis nearest the origin (unit omega)
        sel = torch.nonzero(search.moves[:, d])[:, 0]
        search.pose[:, d] = theta + _rotate(search, w, centre, angles, sel, down[d])
    return search.pose


def _yaw_delta(pose: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Update coordinates ``(B, D)`` of a rotation by ``yaw (B,)`` about the vertical through the root."""
    delta = torch.zeros_like(pose)
    delta[:, 5] = yaw
    delta[:, 0:3] = -torch.cross(delta[:, 3:6], pose[:, 0:3], dim=-1)
    return delta
