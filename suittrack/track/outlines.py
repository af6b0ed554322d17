"""Outline sites: points of the segments' occluding contours, tracked with step masks on a blurred grey image
(``tracker.outlines``: :class:`~suittrack.track.config.OutlineConfig`). They are not periodic, so their search may
reach further than the grid's and tell one grid line from the next."""

from __future__ import annotations

import torch

from suittrack.body.visibility import ray_hits
from suittrack.edges.kernels import orientation_index
from suittrack.geometry.se3 import matvec
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable

__all__ = ["select_outline_sites"]


def select_outline_sites(
    table: SiteTable, frames: torch.Tensor, cfg: TrackerConfig, size: tuple[int, int], valid: torch.Tensor | None = None
) -> Sites | None:
    """Points of the segments' occluding contours seen by each usable camera (``valid (B, V)``, None: all),
    flattened over (item, view, sample).

    On the surface ``(rx(h) cos phi, ry(h) sin phi, h)`` the contour seen from a centre ``C`` (local
    coordinates) solves ``n(h, phi) . (C - X(h, phi)) = 0``; the untapered solution
    ``A cos phi + B sin phi = rx ry`` (``A = ry Cx``, ``B = rx Cy``) starts two Newton steps that add the taper.
    """
    c = cfg
    width, height = size
    cams = table.cams
    B, V = frames.shape[0], len(cams)
    seg, h = table.o_segment, table.o_h
    rx, ry, drx, dry = table.o_radii.unbind(-1)
    F = frames[:, seg]  # (B, K, 4, 4)
    R, t = F[..., :3, :3], F[..., :3, 3]
    C = cams.centers.to(frames.dtype)  # (V, 3)
    Cl = ((C[None, :, None, :] - t[:, None])[..., None, :] @ R[:, None]).squeeze(-2)  # (B, V, K, 3) = R^T (C - t)
    Cx, Cy, Cz = Cl.unbind(-1)
    A, Bc = ry * Cx, rx * Cy
    rho = torch.sqrt(A * A + Bc * Bc)
    seen = rho > rx * ry * 1.0001  # the camera is outside the segment's cylinder
    base = torch.atan2(Bc, A)
    half = torch.acos((rx * ry / rho.clamp(min=1e-9)).clamp(-1, 1))
    phis = torch.stack([base + half, base - half], dim=-1)  # (B, V, K, 2)

    def f(phi):
        cs, sn = torch.cos(phi), torch.sin(phi)
        e = lambda x: x[..., None]  # noqa: E731
        return (
            e(ry) * cs * (e(Cx) - e(rx) * cs)
            + e(rx) * sn * (e(Cy) - e(ry) * sn)
            - (e(rx) * e(dry) * sn * sn + e(ry) * e(drx) * cs * cs) * (e(Cz) - e(h))
        )

    for _ in range(2):
        d = 1e-4
        slope = (f(phis + d) - f(phis - d)) / (2 * d)
        phis = phis - f(phis) / torch.where(slope.abs() > 1e-12, slope, torch.ones_like(slope))
    cs, sn = torch.cos(phis), torch.sin(phis)
    local = torch.stack([rx[..., None] * cs, ry[..., None] * sn, h[:, None].expand_as(cs)], dim=-1)  # (B, V, K, 2, 3)
    along = torch.stack([drx[..., None] * cs, dry[..., None] * sn, torch.ones_like(cs)], dim=-1)
    Xw = matvec(R[:, None, :, None], local) + t[:, None, :, None]  # (B, V, K, 2, 3)
    Aw = matvec(R[:, None, :, None], along)
    K = h.shape[0]
    Xf = Xw.reshape(B, V, K * 2, 3)
    view = torch.arange(V, device=frames.device)[None, :, None].expand(B, V, K * 2)
    pix, depth, J = cams.project_sites(Xf.reshape(-1, 3), view.reshape(-1))
    tan = matvec(J, Aw.reshape(-1, 3))
    tan_len = tan.norm(dim=-1).clamp(min=1e-9)
    normal = torch.stack([-tan[:, 1], tan[:, 0]], dim=-1) / tan_len[:, None]
    ray = Xf - C[None, :, None, :]
    length = ray.norm(dim=-1)
    hidden = ray_hits(
        table.shapes,
        frames,
        C[None, :, None, :].expand_as(ray).reshape(B, -1, 3),
        ray.reshape(B, -1, 3),
        (1.0 - 0.01 / length.clamp(min=1e-6)).reshape(B, -1),
    ).reshape(B, V, K * 2)
    margin = c.outlines.range + c.edges.mask_size
    pix = pix.reshape(B, V, K * 2, 2)
    inside = (
        (pix[..., 0] > margin)
        & (pix[..., 0] < width - 1 - margin)
        & (pix[..., 1] > margin)
        & (pix[..., 1] < height - 1 - margin)
    )
    ok = (
        seen.repeat_interleave(2, dim=-1)
        & ~hidden
        & inside
        & (depth.reshape(B, V, K * 2) > 0)
        & (tan_len.reshape(B, V, K * 2) > 1e-3)
    )
    if valid is not None:
        ok = ok & valid[:, :, None]
    idx = torch.nonzero(ok)
    if len(idx) == 0:
        return None
    b, v, n = idx.unbind(1)
    flat = (b * V + v) * (K * 2) + n
    tan_sel = tan[flat]
    return Sites(
        b=b,
        v=v,
        image=b * V + v,
        pix=pix[b, v, n],
        normal=normal[flat],
        kernel=table.step_bank[orientation_index(tan_sel, c.edges.orientations)],
        range=torch.full_like(b, c.outlines.range),
        local=local.reshape(B, V, K * 2, 3)[b, v, n],
        seg=seg.repeat_interleave(2)[n],
        sample=torch.full_like(b, -1),
    )
