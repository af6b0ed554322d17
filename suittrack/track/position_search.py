"""The root's position searched on one 3-D grid, height and horizontal position together (``tracker.start.position``).

The coarse search (:mod:`~suittrack.track.coarse`) settles the root's height first, on a line, at the predicted
horizontal position, and only then searches the horizontal grid at that height. Where the prediction is several
centimetres off horizontally (a start, whose prediction has no velocity: a run at 60 fps moves 5 cm a frame), the
height chosen there is off by about a centimetre, and the score's peak in height is narrow (about +-1 cm on the
blurred maps): the horizontal grid at the wrong height then prefers a shift of the wrong grid period, and the joint
angles searched after it follow. Searching the three coordinates jointly finds the peak; the coarse search then
refines from there.

A hypothesis moves every site by one world translation, so it is scored like the coarse search's translations: the
summed grey ridge-mask response of the sites at their projections in all views (no forward kinematics).
"""

from __future__ import annotations

import torch

from suittrack.edges.kernels import orientation_index
from suittrack.edges.moving_edges import PaddedMaps, mask_responses
from suittrack.geometry.camera import project_packed
from suittrack.track.sites import Sites, SiteTable, site_points

__all__ = ["position_grid", "position_search"]


def position_grid(
    half_xy: float, step_xy: float, half_z: float, step_z: float, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """``(H, 3)`` the world shifts of the joint grid: every ``step_xy`` over ``+-half_xy`` in x and y, every ``step_z``
    over ``+-half_z`` in height."""
    xy = torch.arange(-half_xy, half_xy + 1e-9, step_xy, dtype=dtype, device=device)
    z = torch.arange(-half_z, half_z + 1e-9, step_z, dtype=dtype, device=device)
    X, Y, Z = torch.meshgrid(xy, xy, z, indexing="ij")
    return torch.stack([X.reshape(-1), Y.reshape(-1), Z.reshape(-1)], -1)


def position_search(
    table: SiteTable,
    maps: PaddedMaps,
    sites: Sites,
    frames: torch.Tensor,
    pose: torch.Tensor,
    shifts: torch.Tensor,
    chunk: int = 256,
) -> torch.Tensor:
    """The root's world position moved by the best of ``shifts`` for each item (module docstring).

    Args:
        maps: the coarse search's blurred grey maps; sites: ``M`` sites selected at ``pose``.
        frames: ``(B, S, 4, 4)`` the segment transforms at ``pose (B, D)`` (a 6-DOF root: ``pose[:, :3]`` is its world
            position).
        shifts: ``(H, 3)`` world translations (:func:`position_grid`), scored in chunks of ``chunk``.

    Returns:
        ``(B, D)`` the pose with ``pose[:, :3]`` moved by each item's winning shift (unchanged where no site scored).
    """
    B, M = pose.shape[0], len(sites)
    if M == 0:
        return pose
    X = site_points(frames, sites.b, sites.seg, sites.local)  # (M, 3)
    tangent = torch.stack([sites.normal[:, 1], -sites.normal[:, 0]], -1)
    kernels = table.grey_bank[orientation_index(tangent, table.grey_bank.shape[0])]  # the coarse search's masks
    P = table.cams._packed().index_select(0, sites.v)[:, None]  # (M, 1, 23)
    shifts = shifts.to(X)
    scores = []
    for lo in range(0, shifts.shape[0], chunk):
        part = shifts[lo : lo + chunk]
        pix = project_packed(X[:, None, :] + part[None], P)[0]  # (M, h, 2)
        resp, inside = mask_responses(maps, sites.image, pix, kernels)
        resp = torch.where(inside, resp, torch.zeros_like(resp)).to(X.dtype)
        scores.append(torch.zeros(B, part.shape[0], dtype=X.dtype, device=X.device).index_add_(0, sites.b, resp))
    score = torch.cat(scores, 1)  # (B, H)
    scored = torch.zeros(B, dtype=torch.bool, device=pose.device).index_fill_(0, sites.b, True)
    best = shifts[score.argmax(1)] * scored[:, None]
    moved = pose.clone()
    moved[:, 0:3] = pose[:, 0:3] + best.to(pose)
    return moved
