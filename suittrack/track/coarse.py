"""The coarse search: exhaustive multi-view template search around the prediction, before the fine rounds.

First the root's height (on a line from the last frame's height to the predicted one, ``+-tracker.coarse.vertical_m``),
then the root translation on a horizontal grid, then the yaw about the vertical (with ``coarse.tilt`` the turns about
the world's two horizontal axes through the root too) and every joint angle in chain order; each coordinate keeps the
hypothesis whose summed grey ridge-mask response of the sites it moves, at their exact projections in all usable views,
is largest. A shift of one grid period fits one view but not the others, so the multi-view score tells the periods apart
where a local search cannot.

No forward kinematics per hypothesis: changing one coordinate by ``delta`` moves every point it moves by one rigid
motion of the world, ``exp(delta xi')`` with ``xi'`` that coordinate's spatial twist (eq. 4), a translation for the
root's position and a rotation about the vertical through the root for its yaw. The search therefore carries the
sites' world points and the spatial twists of the coordinates: a hypothesis is a rotation (or translation) of the
points it moves, and the winner is applied to those points and to the twists of the coordinates below it in the
chain. The result equals a search that recomputes the chain for every hypothesis (up to rounding).

Coordinates that move disjoint sets of segments do not change each other's scores or twists, so the joint angles are
searched in waves (:func:`coordinate_waves`): the four limbs' k-th angles in one pass, with one scoring group per
item and coordinate; the result is the sequential search's.
"""

from __future__ import annotations

import math

import torch

from suittrack import compiled
from suittrack.body.skeleton import Skeleton
from suittrack.compiled.coarse import coarse_search_cpu
from suittrack.edges.kernels import orientation_index
from suittrack.edges.moving_edges import PaddedMaps, corner_kernels, mask_responses
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import project_packed
from suittrack.geometry.se3 import hat, matvec
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable, site_points

ROOT_AXES = torch.eye(3, dtype=torch.float64)[[2, 0, 1]]
"""The axes of the coarse search's turns of the whole body about its root: the vertical (the yaw), then the world's x
and y (the tilts, ``coarse.tilt``)."""

__all__ = [
    "ROOT_AXES",
    "coarse_search",
    "turn_twist",
    "yaw_twist",
    "downstream_dofs",
    "coordinate_waves",
    "translation_grids",
]


def yaw_twist(pose: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """Update coordinates rotating the body by each of ``angles`` about the vertical through its root position
    (:func:`turn_twist` about ``(0, 0, 1)``).

    Args:
        pose: ``(B, D)``; angles: ``(H,)`` shared by the items, or ``(B, H)`` per item.

    Returns:
        ``(B, H, D)``.
    """
    return turn_twist(pose, angles, ROOT_AXES[0])


def turn_twist(pose: torch.Tensor, angles: torch.Tensor, axis: torch.Tensor) -> torch.Tensor:
    """Update coordinates rotating the body by each of ``angles`` about the world's unit ``axis (3,)`` through its root
    position (a spatial twist of the root: ``omega = angle axis``, ``v = -omega x p``).

    Args:
        pose: ``(B, D)``; angles: ``(H,)`` shared by the items, or ``(B, H)`` per item.

    Returns:
        ``(B, H, D)``.
    """
    angles = angles.to(pose).expand(pose.shape[0], -1)  # (B, H)
    delta = pose.new_zeros(*angles.shape, pose.shape[1])
    delta[..., 3:6] = angles[..., None] * axis.to(pose)
    delta[..., 0:3] = -torch.cross(delta[..., 3:6], pose[:, None, 0:3].expand_as(delta[..., 3:6]), dim=-1)
    return delta


def translation_grids(half_width: float, step: float, levels: int) -> list[torch.Tensor]:
    """The horizontal grids of the root translation, searched one after the other, each around the last one's winner.

    One level: every ``step`` over ``+-half_width``. ``L`` levels: the grid at ``2^(L-1)`` steps over the same
    range, then ``L - 1`` times the 3 x 3 at half the last spacing, down to ``step``.

    Returns:
        float64 ``(H_l, 2)`` ``(dx, dy)`` shifts per level, row ``i n + j`` at ``(x_i, y_j)``.
    """
    if levels < 1:
        raise SuitTrackError(f"tracker.coarse.translation_levels: expected an integer >= 1, got {levels}")
    spacing = step * 2 ** (levels - 1)
    grids = []
    for level in range(levels):
        steps = (
            torch.arange(-half_width, half_width + 1e-9, spacing, dtype=torch.float64)
            if level == 0
            else torch.tensor([-spacing, 0.0, spacing], dtype=torch.float64)
        )
        dx, dy = torch.meshgrid(steps, steps, indexing="ij")
        grids.append(torch.stack([dx.reshape(-1), dy.reshape(-1)], -1))
        spacing /= 2
    return grids


def downstream_dofs(skeleton: Skeleton, device: torch.device | str | None = None) -> torch.Tensor:
    """``(D, D)`` bool: entry ``(d, e)`` is true when revolute coordinate ``e`` comes after ``d`` in the chain and
    its axis is moved by ``d`` (so its spatial twist changes when ``d`` does)."""
    D, root = skeleton.num_dofs, skeleton.root_dof
    mask = skeleton.dof_mask(device)  # (S, D)
    owner = torch.zeros(D, dtype=torch.long, device=device)
    for s in range(len(skeleton.segments)):
        owner[skeleton.joint_dofs(s)] = s
    later = torch.arange(D, device=device)[None, :] > torch.arange(D, device=device)[:, None]
    down = later & mask[owner].T  # (d, e): e after d and e's segment moved by d
    down[:, :root] = False
    return down


def _rodrigues(omega: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotations by ``angle (*)`` about unit axes ``omega (*, 3)`` -> ``(*, 3, 3)``."""
    K = hat(omega)
    s, c = torch.sin(angle)[..., None, None], torch.cos(angle)[..., None, None]
    return torch.eye(3, dtype=omega.dtype, device=omega.device) + s * K + (1 - c) * (K @ K)


def grey_kernels(table: SiteTable, sites: Sites) -> torch.Tensor:
    """``(M, k, k)`` the grey mask of each site's orientation, the scores' masks."""
    tangent = torch.stack([sites.normal[:, 1], -sites.normal[:, 0]], -1)
    return table.grey_bank[orientation_index(tangent, table.grey_bank.shape[0])]


class _Search:
    """The state of one coarse search: the sites' world points, their cameras and masks, the pose and the twists."""

    def __init__(
        self, skeleton: Skeleton, table: SiteTable, maps: PaddedMaps, sites: Sites, pose: torch.Tensor
    ) -> None:
        self.sk, self.maps, self.sites, self.pose = skeleton, maps, sites, pose.clone()
        frames, self.twists = skeleton.segment_transforms_and_twists(pose)  # (B, S, 4, 4), (B, D, 6)
        self.X = site_points(frames, sites.b, sites.seg, sites.local)  # (M, 3)
        cams = table.cams
        self.kernels = grey_kernels(table, sites)
        self.corners = corner_kernels(self.kernels)
        self.packed = cams._packed()
        self.moves = table.dof_mask[sites.seg]  # (M, D)
        self.B = pose.shape[0]

    def _pixels(self, sel: torch.Tensor, Xh: torch.Tensor) -> torch.Tensor:
        """Projections ``(m, H, 2)`` of the points ``Xh (m, H, 3)`` of sites ``sel (m,)`` in their views (torch)."""
        P = self.packed.index_select(0, self.sites.v[sel])[:, None]  # (m, 1, 23)
        return project_packed(Xh, P)[0]

    def best(
        self, sel: torch.Tensor, R: torch.Tensor | None, c: torch.Tensor, group: torch.Tensor, groups: int
    ) -> torch.Tensor:
        """``(groups,)`` the winning hypothesis of each scoring group: the sites ``sel (m,)`` of group ``group (m,)``
        moved by its hypotheses ``X -> R X + c`` (``R (groups, H, 3, 3)`` or None for translations, ``c (groups, H,
        3)``); a group without a scored site keeps hypothesis ``H // 2``."""
        H = c.shape[1]
        if len(sel) == 0:
            return torch.full((groups,), H // 2, dtype=torch.long, device=c.device)
        s, maps = self.sites, self.maps
        Xs = self.X[sel][:, None, :]
        Xh = (Xs if R is None else matvec(R[group], Xs)) + c[group]
        pix = self._pixels(sel, Xh)
        resp, inside = mask_responses(maps, s.image[sel], pix, self.kernels[sel], self.corners[sel])
        resp = torch.where(inside, resp, torch.zeros_like(resp))
        score = torch.zeros(groups, H, dtype=resp.dtype, device=resp.device).index_add_(0, group, resp)
        scored = torch.zeros(groups, dtype=torch.bool, device=group.device).index_fill_(0, group, True)
        return torch.where(scored, score.argmax(dim=1), H // 2)

    def move(
        self,
        sel: torch.Tensor,
        group: torch.Tensor,
        R: torch.Tensor | None,
        p: torch.Tensor,
        dofs: torch.Tensor,
        dof_group: torch.Tensor,
    ) -> None:
        """Apply the rigid motions ``X -> R_g X + p_g`` of ``G = B k`` groups (``R (G, 3, 3)`` or None, ``p (G, 3)``;
        group ``b k + c`` is item ``b``'s ``c``-th motion) to the sites ``sel`` (their groups ``group``) and to the
        spatial twists of the coordinates ``dofs (E,)``, each moved by its item's motion ``dof_group (E,)``."""
        Xs = self.X[sel]
        self.X[sel] = (Xs if R is None else matvec(R[group], Xs)) + p[group]
        if len(dofs) == 0:
            return
        k = p.shape[0] // self.B
        g = torch.arange(self.B, device=p.device)[:, None] * k + dof_group[None, :]  # (B, E)
        tw = self.twists[:, dofs]  # (B, E, 6)
        v, w = tw[..., :3], tw[..., 3:]
        if R is not None:
            v, w = matvec(R[g], v), matvec(R[g], w)
        self.twists[:, dofs] = torch.cat([v + torch.cross(p[g], w, dim=-1), w], dim=-1)


def _translate(search: _Search, shifts: torch.Tensor, dofs: torch.Tensor) -> None:
    """Search the root's position over ``shifts (B, H, 3)`` (world translations) with every site moved."""
    sel = torch.arange(len(search.sites), device=shifts.device)
    b = search.sites.b
    best = search.best(sel, None, shifts, b, search.B)
    p = shifts[torch.arange(search.B, device=shifts.device), best]
    search.pose[:, 0:3] = search.pose[:, 0:3] + p
    search.move(sel, b, None, p, dofs, torch.zeros_like(dofs))


def _rotate(
    search: _Search,
    omega: torch.Tensor,
    centre: torch.Tensor,
    angles: torch.Tensor,
    sel: torch.Tensor,
    which: torch.Tensor,
    dofs: torch.Tensor,
    dof_group: torch.Tensor,
) -> torch.Tensor:
    """Search rotations of ``k`` independent coordinates at once: for item ``b`` and coordinate ``c``, rotations
    by ``angles[b, c] (H,)`` about the axis ``omega[b, c]`` through ``centre[b, c]`` (all ``(B, k, ...)``) of the
    sites ``sel`` whose coordinate is ``which (m,)``. Returns the winning angles ``(B, k)``, applied to the points
    and to the twists of ``dofs`` (moved by coordinate ``dof_group``), not to the pose."""
    B, k, H = angles.shape
    R = _rodrigues(omega[:, :, None].expand(-1, -1, H, -1), angles).reshape(B * k, H, 3, 3)
    centre = centre.reshape(B * k, 3)
    group = search.sites.b[sel] * k + which  # (m,)
    best = search.best(sel, R, centre[:, None] - matvec(R, centre[:, None]), group, B * k)
    Rb = R[torch.arange(B * k, device=angles.device), best]  # (B k, 3, 3)
    search.move(sel, group, Rb, centre - matvec(Rb, centre), dofs, dof_group)
    return angles.reshape(B * k, H)[torch.arange(B * k, device=angles.device), best].reshape(B, k)


def coordinate_waves(skeleton: Skeleton, device: torch.device | str | None = None) -> list[torch.Tensor]:
    """The joint coordinates in waves of independent ones, in chain order: a coordinate joins the wave after the last
    one holding an earlier coordinate that moves a segment it moves too (the four limbs' first angles form one
    wave). Searching a wave at once gives the sequential search's result, in a third of the passes.

    Returns:
        Long tensors of coordinate indices, one per wave.
    """
    mask = skeleton.dof_mask()  # (S, D)
    wave: dict[int, int] = {}
    for d in range(skeleton.root_dof, skeleton.num_dofs):
        earlier = [wave[e] for e in wave if bool((mask[:, e] & mask[:, d]).any())]
        wave[d] = 1 + max(earlier, default=-1)
    count = 1 + max(wave.values(), default=-1)
    return [torch.tensor([d for d, w in wave.items() if w == i], dtype=torch.long, device=device) for i in range(count)]


def coarse_search(
    skeleton: Skeleton,
    table: SiteTable,
    maps: PaddedMaps,
    sites: Sites,
    pose: torch.Tensor,
    cfg: TrackerConfig,
    last_height: torch.Tensor | None = None,
    down: torch.Tensor | None = None,
    waves: list[torch.Tensor] | None = None,
) -> torch.Tensor:
    """The coarse search (module docstring) from ``pose (B, D)`` with ``sites`` selected there.

    Args:
        maps: the blurred grey maps the hypotheses are scored in.
        last_height: ``(B,)`` the root's height in the last frame (None: the predicted one).
        down: :func:`downstream_dofs` of the skeleton, waves: its :func:`coordinate_waves` (computed where None).

    Returns:
        ``(B, D)`` the corrected pose.
    """
    sk = skeleton
    down = downstream_dofs(sk, pose.device) if down is None else down
    waves = coordinate_waves(sk, pose.device) if waves is None else waves
    c = cfg.coarse
    grids = translation_grids(c.translation_m, c.translation_step_m, c.translation_levels)
    if compiled.active(pose, maps.flat):  # the whole search in one compiled call
        kernels = grey_kernels(table, sites)
        return coarse_search_cpu(sk, table, maps, sites, kernels, pose, cfg, last_height, down, waves, grids)
    search = _Search(sk, table, maps, sites, pose)
    joints = torch.arange(sk.root_dof, sk.num_dofs, device=pose.device)  # every joint axis moves with the root
    if sk.root_dof == 6:
        _translations(search, cfg, last_height, grids, joints)
    a, st = math.radians(cfg.coarse.angle_deg), math.radians(cfg.coarse.angle_step_deg)
    deltas = torch.arange(-a, a + 1e-9, st, dtype=pose.dtype, device=pose.device)
    if sk.root_dof == 6:  # about the vertical through the root (a left rotation of the whole body), then the tilts
        for axis in ROOT_AXES[: 3 if c.tilt else 1]:
            _turn(search, sk, deltas, joints, axis)
    _joint_waves(search, sk, deltas, down, waves)
    return search.pose


def _translations(
    search: _Search,
    cfg: TrackerConfig,
    last_height: torch.Tensor | None,
    grids: list[torch.Tensor],
    joints: torch.Tensor,
) -> None:
    """The root's translations of the coarse search (a free root): the vertical sweep from the last frame's height
    (``vertical_m``) and the horizontal grids, each level in turn; ``search.pose`` is updated in place."""
    dtype, device = search.pose.dtype, search.pose.device
    if cfg.coarse.vertical_m > 0:
        z = search.pose[:, 2]
        last = z if last_height is None else last_height
        lo, hi = torch.minimum(z, last) - cfg.coarse.vertical_m, torch.maximum(z, last) + cfg.coarse.vertical_m
        n = max(2, int(math.ceil(float((hi - lo).max()) / (cfg.coarse.translation_step_m / 2))) + 1)
        u = torch.linspace(0, 1, n, dtype=dtype, device=device)
        shifts = torch.zeros(search.B, n, 3, dtype=dtype, device=device)
        shifts[..., 2] = lo[:, None] + (hi - lo)[:, None] * u - z[:, None]
        _translate(search, shifts, joints)
    for grid in grids:
        shifts = torch.nn.functional.pad(grid.to(dtype=dtype, device=device), (0, 1))
        _translate(search, shifts.expand(search.B, -1, -1), joints)


def _turn(search: _Search, sk: Skeleton, deltas: torch.Tensor, joints: torch.Tensor, axis: torch.Tensor) -> None:
    """The whole body about the world's ``axis (3,)`` through the root by the best of ``deltas (A,)`` radians (a free
    root: the yaw about the vertical, the tilts about the horizontal axes); ``search.pose`` is updated in place."""
    dtype, device = search.pose.dtype, search.pose.device
    everyone = torch.arange(len(search.sites), device=device)
    angle = _rotate(
        search,
        axis.to(dtype=dtype, device=device).expand(search.B, 1, 3),
        search.pose[:, None, 0:3].clone(),
        deltas.expand(search.B, 1, -1),
        everyone,
        torch.zeros_like(everyone),
        joints,
        torch.zeros_like(joints),
    )[:, 0]
    search.pose = sk.apply_update(search.pose, turn_twist(search.pose, angle[:, None], axis)[:, 0])


def _joint_waves(
    search: _Search, sk: Skeleton, deltas: torch.Tensor, down: torch.Tensor, waves: list[torch.Tensor]
) -> None:
    """The coarse search's joint angles, wave by wave (the coordinates of a wave move disjoint segments): each by the
    best of ``deltas (A,)`` radians within its limits; ``search.pose`` is updated in place."""
    lim = torch.as_tensor(sk.limits, dtype=search.pose.dtype, device=search.pose.device)
    for ds in waves:
        theta = search.pose[:, ds]  # (B, k)
        angles = (
            torch.maximum(torch.minimum(theta[..., None] + deltas, lim[ds, 1, None]), lim[ds, 0, None])
            - theta[..., None]
        )
        w, v = search.twists[:, ds, 3:], search.twists[:, ds, :3]
        centre = torch.cross(w, v, dim=-1)  # the point of each axis nearest the origin (unit omega)
        moved = search.moves[:, ds]  # (M, k), at most one true per site: a wave's coordinates move disjoint segments
        sel = torch.nonzero(moved.any(1))[:, 0]
        which = moved[sel].long().argmax(1)
        owner = down[ds].long()  # (k, D): the coordinates below each one
        dofs = torch.nonzero(owner.any(0))[:, 0]
        search.pose[:, ds] = theta + _rotate(search, w, centre, angles, sel, which, dofs, owner[:, dofs].argmax(0))
