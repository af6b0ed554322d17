"""The fine rounds of a frame (:func:`fine_rounds`): ``solve.rounds`` times select the sites, search their edges along
the normals, and take the Gauss-Newton steps on the matches (with the crosses' rows where given). Every round in one
compiled call where it applies (:func:`~suittrack.compiled.rounds.rounds_cpu`), else round by round in torch."""

from __future__ import annotations

from typing import Any

import torch

from suittrack import compiled
from suittrack.body.skeleton import Skeleton
from suittrack.body.visibility import CULL_MARGIN, VISIBILITY_EPS
from suittrack.compiled.rounds import rounds_cpu
from suittrack.edges.moving_edges import search_along_normals
from suittrack.track.config import TrackerConfig
from suittrack.track.cross_step import CrossEvidence
from suittrack.track.maps import FrameMaps, site_responses
from suittrack.track.outlines import select_outline_sites
from suittrack.track.sites import Sites, SiteTable, reproject_sites, select_sites
from suittrack.track.solver import Matches, RoundStats, gauss_newton, measure
from suittrack.track.types import TrackState

__all__ = ["fine_rounds", "search_sites"]


def fine_rounds(
    sk: Skeleton,
    table: SiteTable,
    cfg: TrackerConfig,
    size: tuple[int, int],
    pose: torch.Tensor,
    predicted: torch.Tensor,
    maps: FrameMaps,
    state: TrackState,
    valid: torch.Tensor | None,
    threshold: torch.Tensor,
    crosses: CrossEvidence | None = None,
) -> tuple[torch.Tensor, RoundStats | None, torch.Tensor]:
    """The rounds from ``pose (B, D)`` (module docstring), the joint angles pulled towards ``predicted (B, D)``.

    Args:
        size: ``(width, height)``; state: the sequence's (the previous frame's pose and maps); valid: ``(B, V)``
        usable views or None; threshold: ``(B,)`` each item's minimum match response; crosses: the frame's cross
        rows, in the last ``crosses.rounds`` rounds.

    Returns:
        The pose, the last round's statistics (None without a match) and its candidate sites per item and segment
        ``(B, S)``.
    """
    R = cfg.solve.rounds
    joint = 0 if crosses is None else (R if cfg.crosses.rounds <= 0 else min(cfg.crosses.rounds, R))
    first = 0  # the first round of the torch loop
    if joint < R and compiled.active(pose, maps.fine.flat):  # the rounds before the crosses'
        args = (table.bank, maps.fine, state.maps, threshold, VISIBILITY_EPS, CULL_MARGIN, R - joint, maps.grey)
        pose, stats, candidates = rounds_cpu(sk, table, cfg, size, pose, predicted, state.pose, valid, *args)
        if joint == 0:  # every round in one compiled call
            return pose, None if stats is None else RoundStats(*stats), candidates
        first = R - joint
    prev_frames = sk.segment_transforms(state.pose) if state.maps is not None else None
    B, S = pose.shape[0], len(sk.segments)
    matches, candidates = None, torch.zeros(B, S, dtype=pose.dtype, device=pose.device)
    sites: Sites | None = None
    for rnd in range(first, R):
        chain = sk.segment_transforms_and_twists(pose)
        if rnd == first or cfg.sites.reselect or sites is None:
            sites = select_sites(table, chain[0], cfg, size, valid)
        else:  # the first round's sites, at the new pose
            sites = reproject_sites(table, chain[0], sites, cfg, size)
        found = search_sites(table, cfg, size, chain[0], sites, maps, state, prev_frames, valid, threshold)
        if not found:
            break
        grid = sites is not None and found[0][0] is sites  # the candidates are the grid sites' (not the outlines')
        cells = torch.bincount(sites.b * S + sites.seg, minlength=B * S) if grid else pose.new_zeros(B * S)  # type: ignore[union-attr]
        candidates = cells.view(B, S).to(pose.dtype)
        kept = Sites.cat([s.subset(res.valid) for s, res in found])
        if len(kept) == 0:
            break
        offset = torch.cat([res.offset[res.valid] for _, res in found]).to(pose.dtype)
        target = kept.pix + offset[:, None] * kept.normal
        flags = kept.sample < 0 if maps.grey is not None else None  # the outline sites'
        matches = Matches(kept.b, kept.v, kept.seg, kept.local, kept.normal, target, flags)
        extra = crosses.rows if crosses is not None and rnd >= R - joint else None
        pose = gauss_newton(sk, table, pose, matches, predicted, cfg, chain, extra)
    return pose, None if matches is None else measure(sk, table, pose, matches.grid(), cfg), candidates


def search_sites(
    table: SiteTable,
    cfg: TrackerConfig,
    size: tuple[int, int],
    frames: torch.Tensor,
    sites: Sites | None,
    maps: FrameMaps,
    state: TrackState,
    prev_frames: torch.Tensor | None,
    valid: torch.Tensor | None,
    threshold: torch.Tensor,
) -> list[tuple[Sites, Any]]:
    """One round's 1-D searches: the grid sites' in the fine maps (against their responses in the previous frame),
    and the outline sites' in the grey maps where the outlines are on; ``(sites, result)`` per kind that has sites."""
    found: list[tuple[Sites, Any]] = []
    if sites is not None:
        prev = None  # zeta_prev: the site's response in the previous frame at the previous pose
        if state.maps is not None and prev_frames is not None:
            prev = site_responses(table, state.maps, prev_frames, sites)
        s = cfg.search
        res = search_along_normals(
            maps.fine, sites.image, sites.pix, sites.normal, sites.kernel, sites.range, s.range, prev,
            threshold[sites.b].to(maps.fine.flat.dtype), s.mu, nearest=s.choice == "nearest",
        )  # fmt: skip
        found.append((sites, res))
    if maps.grey is not None:
        outline = select_outline_sites(table, frames, cfg, size, valid)
        if outline is not None:
            o = cfg.outlines
            res = search_along_normals(
                maps.grey, outline.image, outline.pix, outline.normal, outline.kernel, outline.range, o.range, None,
                o.threshold, cfg.search.mu, absolute=True, nearest=True,
            )  # fmt: skip
            found.append((outline, res))
    return found
