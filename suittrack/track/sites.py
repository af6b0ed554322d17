"""Tracking sites: the table of model samples built once per body, and the selection of those seen in a frame.

The table (:class:`SiteTable`) holds fine samples of every grid curve in segment coordinates with what the on-screen
selection needs: normals and tangents, the points of the neighbouring grid lines (for the projected spacing) and
where each curve starts. :func:`select_sites` keeps, at a pose, one site every ``sites.step_px`` pixels along each
projected curve among the samples that face the camera, that no segment hides, whose neighbouring lines are far
enough on screen and that lie inside the image, flattened over (item, view, sample) into one :class:`Sites` record.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import transform_local_points
from suittrack.body.suit import Suit
from suittrack.body.surface import Sizes
from suittrack.body.visibility import CULL_MARGIN, VISIBILITY_EPS, ShapeTable, site_visibility
from suittrack.compiled.sites import select_cpu
from suittrack.edges.kernels import orientation_index, ridge_kernel_bank, step_kernel_bank
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import matvec
from suittrack.track.config import TrackerConfig

__all__ = ["Sites", "SiteTable", "curve_samples", "select_sites", "reproject_sites", "site_points"]


@dataclass
class Sites:
    """Sites of a batch, flattened over (item, view, sample); ``M`` of them.

    Attributes:
        b, v: ``(M,)`` long item and view; image: ``(M,)`` long ``b * V + v`` (the edge map's index).
        pix: ``(M, 2)`` projections; normal: ``(M, 2)`` unit image normals; kernel: ``(M, k, k)`` masks.
        range: ``(M,)`` long search half-ranges; local: ``(M, 3)`` segment coordinates; seg: ``(M,)`` long segment;
        sample: ``(M,)`` long row of the :class:`SiteTable` (-1 for outline sites, which are not table samples).
    """

    b: torch.Tensor
    v: torch.Tensor
    image: torch.Tensor
    pix: torch.Tensor
    normal: torch.Tensor
    kernel: torch.Tensor
    range: torch.Tensor
    local: torch.Tensor
    seg: torch.Tensor
    sample: torch.Tensor

    def __len__(self) -> int:
        return int(self.b.shape[0])

    def subset(self, index: torch.Tensor | slice) -> Sites:
        """The sites at ``index`` (a bool mask, long indices or a slice)."""
        return Sites(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @staticmethod
    def cat(parts: list[Sites]) -> Sites:
        """Sites of several records, in order."""
        return Sites(**{f.name: torch.cat([getattr(p, f.name) for p in parts]) for f in fields(Sites)})


def _neighbour_points(seg, h: np.ndarray, phi: np.ndarray, line: np.ndarray, ring_site: np.ndarray) -> np.ndarray:
    """``(n, 2, 3)`` points of the neighbouring grid lines: a ring's are the adjacent rings at the same angle, a
    meridian's the adjacent meridians at the same height (a missing neighbour at the grid's end repeats the other)."""
    rings, mers = seg.grid.rings, seg.grid.meridians
    lo_r = rings[np.clip(line - 1, 0, len(rings) - 1)]
    hi_r = rings[np.clip(line + 1, 0, len(rings) - 1)]
    lo_r = np.where(line - 1 < 0, hi_r, lo_r)
    hi_r = np.where(line + 1 >= len(rings), lo_r, hi_r)
    lo_m = mers[(line - 1) % len(mers)] - np.where(line - 1 < 0, 2 * np.pi, 0)
    hi_m = mers[(line + 1) % len(mers)] + np.where(line + 1 >= len(mers), 2 * np.pi, 0)
    return np.stack(
        [
            seg.shape.surface(np.where(ring_site, ring_h, h), np.where(ring_site, phi, mer_phi))[0]
            for ring_h, mer_phi in ((lo_r, lo_m), (hi_r, hi_m))
        ],
        axis=1,
    )


def curve_samples(suit: Suit, cfg: TrackerConfig) -> dict[str, np.ndarray]:
    """Samples of every curve away from crosses and creases, with their neighbour-line points and curve starts."""
    cv = suit.curves(cfg.sites.curve_step_m)
    keep = np.ones(len(cv["local"]), bool)
    nb = np.zeros((len(cv["local"]), 2, 3))
    for i, seg in enumerate(suit.segments):
        sel = np.flatnonzero(cv["segment"] == i)
        h, phi, line, ring_site = cv["local"][sel, 2], cv["phi"][sel], cv["line"][sel], cv["kind"][sel] == 0
        rings, mers = seg.grid.rings, seg.grid.meridians
        # away from crosses: the other line of a cross lies along the search direction
        _, _, t_phi, t_h = seg.shape.surface(h, phi)
        d_ring = np.abs(h[:, None] - rings[None]).min(1) * np.linalg.norm(t_h, axis=1)
        d_mer = np.abs(np.angle(np.exp(1j * (phi[:, None] - mers[None])))).min(1) * np.linalg.norm(t_phi, axis=1)
        keep[sel[np.where(ring_site, d_mer, d_ring) < cfg.sites.cross_margin * seg.grid.line_width]] = False
        # away from a box's vertical edges: the projected line bends there (inf on a cylinder)
        keep[sel[seg.shape.crease_distance(h, phi) < cfg.sites.crease_margin * seg.grid.line_width]] = False
        nb[sel] = _neighbour_points(seg, h, phi, line, ring_site)
    curve_id = cv["segment"] * 100000 + cv["kind"] * 10000 + cv["line"]
    out = {k: v[keep] for k, v in cv.items()}
    out["neighbours"] = nb[keep]
    _, first = np.unique(curve_id[keep], return_index=True)
    out["curve_start"] = np.zeros(keep.sum(), bool)
    out["curve_start"][first] = True
    return out


class SiteTable:
    """Everything per body and device that the frame step needs and that never changes: the curve samples, the
    outline heights, the mask banks, the cameras and shapes on the device.

    Args:
        model: the body; cameras: the rig; cfg: the tracker options; dtype, device: of the tensors.
    """

    def __init__(
        self, model: BodyModel, cameras: Cameras, cfg: TrackerConfig, dtype: torch.dtype, device: torch.device | str
    ) -> None:
        s = curve_samples(model.suit, cfg)
        t = lambda a, dt=dtype: torch.as_tensor(np.asarray(a), dtype=dt, device=device)  # noqa: E731
        self.local, self.normal, self.tangent = t(s["local"]), t(s["normal"]), t(s["tangent"])
        self.neighbours, self.segment = t(s["neighbours"]), t(s["segment"], torch.long)
        self.curve_start = t(s["curve_start"], torch.bool)
        self.curve_index = torch.cumsum(self.curve_start.long(), 0) - 1
        self.curve_first = torch.nonzero(self.curve_start)[:, 0]
        self.dof_mask = model.skeleton.dof_mask(device)
        self.cams = cameras.to(device=device, dtype=dtype)
        self.shapes = ShapeTable.from_suit(model.suit, dtype=dtype, device=device)
        self.bank, self.grey_bank = (
            ridge_kernel_bank(
                cfg.edges.orientations,
                cfg.edges.mask_size,
                mode,
                cfg.edges.line_width_px,
                dtype=torch.float32,
                device=device,
            )
            for mode in (cfg.edges.mode, "grey")
        )
        self.step_bank = step_kernel_bank(
            cfg.edges.orientations, cfg.edges.mask_size, dtype=torch.float32, device=device
        )
        hs, segs = [], []  # outline samples: heights along every segment (angles depend on the camera)
        for i, seg in enumerate(model.suit.segments):
            lo, hi = seg.grid.rings[0], seg.grid.rings[-1]
            h = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / cfg.outlines.step_m)) + 1))
            hs.append(h)
            segs.append(np.full(len(h), i))
        self.o_h, self.o_segment = t(np.concatenate(hs)), t(np.concatenate(segs), torch.long)
        # their sizes, evaluated once in float64 (the model's precision) and kept in the tracker's dtype
        h64 = t(np.concatenate(hs), torch.float64)
        o_sizes = ShapeTable.from_suit(model.suit, torch.float64, device).sizes(self.o_segment, h64)
        self.o_sizes = Sizes(*(x.to(dtype) for x in o_sizes))
        self.o_box = self.shapes.segment_box[self.o_segment]
        self.compiled_arrays: dict[str, np.ndarray] | None = None  # the compiled selection's copies, on first use


def site_points(frames: torch.Tensor, b: torch.Tensor, seg: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """World points ``(M, 3)`` of sites.

    Args:
        frames: ``(B, S, 4, 4)``; b: ``(M,)`` long item; seg: ``(M,)`` long segment; local: ``(M, 3)``.
    """
    F = frames[b, seg]
    return matvec(F[:, :3, :3], local) + F[:, :3, 3]


def _one_per_step(pix: torch.Tensor, table: SiteTable, step_px: float) -> torch.Tensor:
    """``(B, V, N)`` bool: the first sample of each ``step_px`` stretch along every projected curve."""
    step = (pix[..., 1:, :] - pix[..., :-1, :]).norm(dim=-1)
    step = torch.cat([torch.zeros_like(step[..., :1]), step], dim=-1)
    step = torch.where(table.curve_start, torch.zeros_like(step), step)
    cum = torch.cumsum(step, dim=-1)
    offset = cum.index_select(-1, table.curve_first)
    cum = cum - offset[..., table.curve_index]
    bucket = torch.floor(cum / step_px)
    prev_bucket = torch.cat([torch.full_like(bucket[..., :1], -1), bucket[..., :-1]], dim=-1)
    return table.curve_start | (bucket != prev_bucket)


def select_sites(
    table: SiteTable, frames: torch.Tensor, cfg: TrackerConfig, size: tuple[int, int], valid: torch.Tensor | None = None
) -> Sites | None:
    """Visible, well-separated sites (module docstring) under segment transforms ``frames (B, S, 4, 4)``.

    The cheap tests run on every sample (its projection: one site per ``sites.step_px``, inside the image, in front of
    the camera); the image Jacobian, the neighbours' spacing and the ray tests only on the samples that pass them.

    Args:
        size: ``(width, height)`` of the images; valid: ``(B, V)`` bool usable views (None: all).

    Returns:
        The sites, or None where there is none.
    """
    if compiled.active(frames, table.local):
        return _select_compiled(table, frames, cfg, size, valid)
    width, height = size
    cams = table.cams
    seg = table.segment
    X = transform_local_points(frames, seg, table.local)  # (B, N, 3)
    pix, depth = cams.project(X)  # (B, V, N, 2), (B, V, N)
    margin = cfg.search.range + cfg.edges.mask_size
    ok = (
        _one_per_step(pix, table, cfg.sites.step_px)
        & (depth > 0)
        & (pix[..., 0] > margin)
        & (pix[..., 0] < width - 1 - margin)
        & (pix[..., 1] > margin)
        & (pix[..., 1] < height - 1 - margin)
    )
    if valid is not None:
        ok = ok & valid[:, :, None]
    b, v, n = torch.nonzero(ok).unbind(1)
    cand = _candidates(table, frames, b, v, n, cfg)
    keep = cand.range >= 1
    ok = torch.zeros_like(ok)
    ok[b[keep], v[keep], n[keep]] = True
    # the ray tests last, only where everything else holds
    normal_w = matvec(frames[:, seg, :3, :3], table.normal)
    seen = site_visibility(
        table.shapes, frames, X, normal_w, seg, cams.centers, min_cos=cfg.sites.min_cos, candidates=ok
    )
    keep = keep & seen[b, v, n]
    return cand.subset(keep) if bool(keep.any()) else None


def reproject_sites(
    table: SiteTable, frames: torch.Tensor, sites: Sites, cfg: TrackerConfig, size: tuple[int, int]
) -> Sites | None:
    """The table sites ``sites`` (selected at another pose) under segment transforms ``frames (B, S, 4, 4)``: pixel,
    normal, mask and range recomputed, those that leave the image or whose range closes dropped
    (``tracker.sites.reselect`` false). Returns None where none is left."""
    cand = _candidates(table, frames, sites.b, sites.v, sites.sample, cfg)
    width, height = size
    margin = cfg.search.range + cfg.edges.mask_size
    u, v = cand.pix[:, 0], cand.pix[:, 1]
    keep = (cand.range >= 1) & (u > margin) & (u < width - 1 - margin) & (v > margin) & (v < height - 1 - margin)
    return cand.subset(keep) if bool(keep.any()) else None


def _select_compiled(
    table: SiteTable, frames: torch.Tensor, cfg: TrackerConfig, size: tuple[int, int], valid: torch.Tensor | None
) -> Sites | None:
    """:func:`select_sites` by the compiled kernel (:func:`suittrack.compiled.sites.select_cpu`)."""
    ints, floats = select_cpu(table, frames, cfg, size, valid, eps=VISIBILITY_EPS, cull=CULL_MARGIN)
    if len(ints) == 0:
        return None
    b, v, n, orient, rng = ints.unbind(1)
    return Sites(
        b=b,
        v=v,
        image=b * len(table.cams) + v,
        pix=floats[:, 0:2],
        normal=floats[:, 2:4],
        kernel=table.bank[orient],
        range=rng,
        local=table.local[n],
        seg=table.segment[n],
        sample=n,
    )


def _candidates(
    table: SiteTable, frames: torch.Tensor, b: torch.Tensor, v: torch.Tensor, n: torch.Tensor, cfg: TrackerConfig
) -> Sites:
    """Samples ``n`` of items ``b`` in views ``v`` as sites: projection, image normal, mask and search range (0 where
    the neighbouring lines are closer on screen than ``sites.min_spacing_px``)."""
    cams, seg = table.cams, table.segment
    F = frames[b, seg[n]]  # (K, 4, 4)
    rot = F[:, :3, :3]
    pix, _, J = cams.project_sites(matvec(rot, table.local[n]) + F[:, :3, 3], v)  # (K, 2), (K, 2, 3)
    tan_img = matvec(J, matvec(rot, table.tangent[n]))  # (K, 2)
    normal_img = torch.stack([-tan_img[:, 1], tan_img[:, 0]], dim=-1) / tan_img.norm(dim=-1).clamp(min=1e-9)[:, None]
    # the on-screen spacing of the neighbouring lines along the normal
    nbw = matvec(rot[:, None], table.neighbours[n]) + F[:, None, :3, 3]  # (K, 2, 3)
    nb_pix, _, _ = cams.project_sites(nbw.reshape(-1, 3), v.repeat_interleave(2))
    spacing = ((nb_pix.reshape(-1, 2, 2) - pix[:, None]) * normal_img[:, None]).sum(-1).abs().amin(-1)
    rng = torch.clamp(torch.floor(cfg.sites.spacing_fraction * spacing), max=cfg.search.range).long()
    rng = torch.where(spacing >= cfg.sites.min_spacing_px, rng, torch.zeros_like(rng))
    return Sites(
        b=b,
        v=v,
        image=b * len(cams) + v,
        pix=pix,
        normal=normal_img,
        kernel=table.bank[orientation_index(tan_img, cfg.edges.orientations)],
        range=rng,
        local=table.local[n],
        seg=seg[n],
        sample=n,
    )
