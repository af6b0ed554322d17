"""Reprojection rows of labelled crosses for the tracker's robust Gauss-Newton (paper section 4, with crosses).

A labelled cross is a 2-D point constraint: the model cross's projection ``u(pose)`` should be its detected position
``t``. Its two rows ``u_x - t_x`` and ``u_y - t_y`` differentiate through the same chain as the edge sites' normal
residuals: the camera's ``du/dX`` (eq. 3, lens distortion included) times the spatial twist of every update
coordinate at the cross's world point (eq. 4: the product of exponentials, each axis's twist carried to the world by
the adjoint of the chain before it), by :func:`suittrack.track.solver.residual_jacobian`, one row per pixel axis.

Weights. The solver minimises ``sum w r^2`` with edge rows of weight (Tukey) at most 1: in those units a residual of
pixel noise ``sigma`` counts ``(r / sigma)^2`` times ``sigma_edge^2``. So a cross row, whose position noise per axis is
``sigma``, has the weight ``(sigma_edge / sigma)^2``: the edge sites' own robust scale (per item, the solver's MAD
scale, floored as the solver floors it) over the cross's noise. That noise depends on the kind of cross: a four-armed
cross sits at its blurred peak (0.10 px RMS per axis on the rendered, noise-free walk), a T-junction at the
intersection of its lines (0.34 px); ``sigma_cross_px`` and ``sigma_tee_px`` are those figures, measured against the
projected ground truth (tests/track/test_cross_rows.py measures them again). Image noise and blur make both larger:
measure them on the capture's own conditions. A cross whose residual exceeds ``reject_px`` gets a Tukey weight of 0: a
wrong label, not noise. The cut is wide on purpose: the point of crosses is a label that the edges cannot see, one grid
period off the prediction.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.track.solver import residual_jacobian

__all__ = ["CrossMatches", "CrossRowConfig", "CrossRows", "cross_residuals", "cross_rows", "cross_weights"]


@dataclass(frozen=True)
class CrossRowConfig:
    """Weights of the cross rows (module docstring).

    Attributes:
        sigma_cross_px: standard deviation of a four-armed cross's detected position, per pixel axis.
        sigma_tee_px: the same for a T-junction (three arms).
        edge_sigma_px: the edge sites' residual scale used where the solver's robust scale is not given (and the
            floor of a given one): the solver's ``solve.min_sigma_px``.
        reject_px: crosses whose reprojection residual (norm) reaches this get weight 0 (Tukey's cut).
    """

    sigma_cross_px: float = 0.1
    sigma_tee_px: float = 0.35
    edge_sigma_px: float = 0.3
    reject_px: float = 40.0


@dataclass
class CrossMatches:
    """Labelled crosses of a batch, flattened: ``M`` of them.

    Attributes:
        b, v, seg: ``(M,)`` long item, view and segment; local: ``(M, 3)`` the model cross, segment-local;
        target: ``(M, 2)`` its detected position, pixels; arms: ``(M,)`` long its arms (4: a cross, 3: a T-junction);
        confidence: ``(M,)`` a weight factor in ``[0, 1]`` (1: a label consistent along its links).
    """

    b: torch.Tensor
    v: torch.Tensor
    seg: torch.Tensor
    local: torch.Tensor
    target: torch.Tensor
    arms: torch.Tensor
    confidence: torch.Tensor

    def __len__(self) -> int:
        return int(self.b.shape[0])


@dataclass
class CrossRows:
    """Rows for :func:`suittrack.solve.irls.damped_step`, two per cross (x then y), ``2 M`` in all.

    Attributes:
        residual: ``(2 M,)`` pixels; jacobian: ``(2 M, D)``; weight: ``(2 M,)``; group: ``(2 M,)`` long item.
    """

    residual: torch.Tensor
    jacobian: torch.Tensor
    weight: torch.Tensor
    group: torch.Tensor


def cross_residuals(
    cameras: Cameras,
    chain: tuple[torch.Tensor, torch.Tensor],
    m: CrossMatches,
    dof_mask: torch.Tensor,
    jacobian: bool = True,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Reprojection residuals of labelled crosses and their Jacobian (eq. 3 through eq. 4).

    Args:
        cameras: the rig, in the dtype and on the device of ``chain``.
        chain: :meth:`Skeleton.segment_transforms_and_twists` at the pose: ``(B, S, 4, 4)`` and ``(B, D, 6)``.
        m: the crosses.
        dof_mask: ``(S, D)`` bool, :meth:`Skeleton.dof_mask`.
        jacobian: also return the Jacobian.

    Returns:
        ``r (M, 2)`` projection minus target and, with ``jacobian``, ``J (M, 2, D)`` with respect to the update
        coordinates of :meth:`Skeleton.apply_update`.
    """
    frames, twists = chain
    F = frames[m.b, m.seg]  # (M, 4, 4)
    X = (F[:, :3, :3] @ m.local[:, :, None])[..., 0] + F[:, :3, 3]
    pix, _, Jp = cameras.project_sites(X, m.v)  # (M, 2), (M, 2, 3)
    r = pix - m.target
    if not jacobian:
        return r, None
    mask = dof_mask[m.seg]
    J = torch.stack([residual_jacobian(twists, m.b, X, Jp[:, a], mask) for a in range(2)], dim=1)
    return r, J


def cross_weights(
    r: torch.Tensor, m: CrossMatches, config: CrossRowConfig, edge_sigma: torch.Tensor | None = None
) -> torch.Tensor:
    """Weights ``(M,)`` of the crosses' rows (module docstring): ``(sigma_edge / sigma)^2`` (``sigma`` the cross's noise
    by its arms) times Tukey's weight of the residual norm at ``reject_px`` times the match's confidence.

    Args:
        r: ``(M, 2)`` residuals; m: the crosses; edge_sigma: ``(B,)`` the edge residuals' robust scale per item
            (the solver's ``RoundStats.sigma``), or None for ``config.edge_sigma_px``.
    """
    if edge_sigma is None:
        scale = torch.full((len(m),), config.edge_sigma_px, dtype=r.dtype, device=r.device)
    else:
        scale = edge_sigma.to(r).nan_to_num(config.edge_sigma_px, config.edge_sigma_px)[m.b]
        scale = scale.clamp(min=config.edge_sigma_px)
    u = (r.norm(dim=-1) / config.reject_px).clamp(max=1.0)
    sigma = torch.where(m.arms == 4, config.sigma_cross_px, config.sigma_tee_px).to(r)
    return (scale / sigma) ** 2 * (1 - u * u) ** 2 * m.confidence.to(r)


def cross_rows(
    cameras: Cameras,
    chain: tuple[torch.Tensor, torch.Tensor],
    m: CrossMatches,
    dof_mask: torch.Tensor,
    config: CrossRowConfig | None = None,
    edge_sigma: torch.Tensor | None = None,
) -> CrossRows:
    """The crosses' rows, residuals, Jacobian, weights and items, flattened for the solver.

    Stack them under the edge sites' rows: ``damped_step(cat([J_edges, rows.jacobian]), cat([r_edges,
    rows.residual]), cat([w_edges, rows.weight]), cat([m.b, rows.group]), B, ...)``.

    Args:
        cameras, chain, m, dof_mask: as :func:`cross_residuals`.
        config: the weights' settings; edge_sigma: ``(B,)`` as :func:`cross_weights`.

    Returns:
        :class:`CrossRows` with rows ordered cross by cross, x then y.
    """
    cfg = config or CrossRowConfig()
    if m.local.shape != (len(m), 3) or m.target.shape != (len(m), 2):
        raise SuitTrackError(
            f"cross matches: expected local (M, 3) and target (M, 2), got {tuple(m.local.shape)}, "
            f"{tuple(m.target.shape)}"
        )
    r, J = cross_residuals(cameras, chain, m, dof_mask)
    assert J is not None
    w = cross_weights(r, m, cfg, edge_sigma)
    return CrossRows(
        residual=r.reshape(-1),
        jacobian=J.reshape(-1, J.shape[-1]),
        weight=w.repeat_interleave(2),
        group=m.b.repeat_interleave(2),
    )
