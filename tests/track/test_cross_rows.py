"""Cross rows: their Jacobian against central differences of the residuals through the skeleton's own update, a
Gauss-Newton on cross rows alone back to the true pose, the rows against the solver's edge rows, the weights and the
detector's noise figures behind them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.visibility import ShapeTable
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.solve.irls import damped_step
from suittrack.track.cross_rows import CrossMatches, CrossRowConfig, cross_residuals, cross_rows, cross_weights
from suittrack.track.cross_table import CrossTable, predict_crosses


@pytest.fixture(scope="module")
def scene():
    """The suit in a bent pose seen by a 5-camera ring with lens distortion, two items, and every visible cross of
    each item as a match with its true projection (plus a little noise) as target."""
    body = build_humanoid()
    cams = Cameras.ring(5, 4.5, [0.8, 2.0], distortion=[-0.1, 0.02]).to(dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    pose = 0.25 * torch.randn(2, body.num_dofs, generator=g, dtype=torch.float64)
    pose[:, 0:3] = torch.tensor([[0.1, -0.2, 1.0], [0.0, 0.1, 0.95]], dtype=torch.float64)
    pose = body.skeleton.apply_update(pose, torch.zeros_like(pose))  # inside the joint limits
    table = CrossTable.from_suit(body.suit, torch.float64)
    pred = predict_crosses(table, body.skeleton.segment_transforms(pose), cams, ShapeTable.from_suit(body.suit))
    b, v, c = np.nonzero(pred.visible)
    target = torch.as_tensor(pred.pix[b, v, c]) + 0.2 * torch.randn(len(b), 2, generator=g, dtype=torch.float64)
    m = CrossMatches(
        b=torch.as_tensor(b),
        v=torch.as_tensor(v),
        seg=torch.as_tensor(table.segment[c]),
        local=table.local[torch.as_tensor(c)],
        target=target,
        arms=torch.where(torch.as_tensor(table.ring[c]) % 5 == 0, 3, 4),
        confidence=torch.ones(len(b), dtype=torch.float64),
    )
    return body, cams, pose, m


def test_jacobian_equals_central_differences(scene):
    body, cams, pose, m = scene
    sk = body.skeleton
    chain = sk.segment_transforms_and_twists(pose)
    _, J = cross_residuals(cams, chain, m, sk.dof_mask())
    eps = 1e-6
    worst = 0.0
    for d in range(sk.num_dofs):
        step = torch.zeros_like(pose)
        step[:, d] = eps
        plus = cross_residuals(
            cams,
            sk.segment_transforms_and_twists(sk.apply_update(pose, step, clamp=False)),
            m,
            sk.dof_mask(),
            jacobian=False,
        )[0]
        minus = cross_residuals(
            cams,
            sk.segment_transforms_and_twists(sk.apply_update(pose, -step, clamp=False)),
            m,
            sk.dof_mask(),
            jacobian=False,
        )[0]
        fd = (plus - minus) / (2 * eps)
        scale = J[:, :, d].abs().max().clamp(min=1.0)
        worst = max(worst, float((J[:, :, d] - fd).abs().max() / scale))
    print(f"\n{len(m)} crosses, 2 items: largest |J - central difference| / max |J| over the 24 columns {worst:.2e}")
    assert worst < 1e-5


def test_gauss_newton_on_cross_rows_returns_to_the_true_pose(scene):
    body, cams, pose, m = scene
    sk = body.skeleton
    exact = CrossMatches(m.b, m.v, m.seg, m.local, m.target.clone(), m.arms, m.confidence)
    exact.target = cross_residuals(cams, sk.segment_transforms_and_twists(pose), exact, sk.dof_mask(), False)[0] + (
        exact.target
    )  # the noise-free projections
    g = torch.Generator().manual_seed(1)
    start = sk.apply_update(pose, 0.05 * torch.randn(pose.shape, generator=g, dtype=torch.float64))
    est = start
    for _ in range(8):
        rows = cross_rows(cams, sk.segment_transforms_and_twists(est), exact, sk.dof_mask())
        delta, _ = damped_step(rows.jacobian, rows.residual, rows.weight, rows.group, 2, damping=1e-3, ridge=1e-9)
        est = sk.apply_update(est, delta)
    joints = (sk.point_positions(est) - sk.point_positions(pose)).norm(dim=-1)
    before = (sk.point_positions(start) - sk.point_positions(pose)).norm(dim=-1)
    print(f"\njoint error {1000 * float(before.max()):.1f} mm -> {1000 * float(joints.max()):.2e} mm")
    assert float(joints.max()) < 1e-6


def test_rows_are_the_residuals_and_jacobian_flattened(scene):
    body, cams, pose, m = scene
    sk = body.skeleton
    chain = sk.segment_transforms_and_twists(pose)
    rows = cross_rows(cams, chain, m, sk.dof_mask())
    r, J = cross_residuals(cams, chain, m, sk.dof_mask())
    assert rows.residual.shape == (2 * len(m),) and rows.jacobian.shape == (2 * len(m), sk.num_dofs)
    np.testing.assert_allclose(rows.residual.numpy(), r.reshape(-1).numpy())
    np.testing.assert_allclose(rows.jacobian.numpy(), J.reshape(-1, sk.num_dofs).numpy())
    np.testing.assert_array_equal(rows.group.numpy(), m.b.repeat_interleave(2).numpy())
    np.testing.assert_allclose(rows.weight.numpy(), cross_weights(r, m, CrossRowConfig()).repeat_interleave(2).numpy())


def test_weights():
    cfg = CrossRowConfig(sigma_cross_px=0.15, sigma_tee_px=0.3, edge_sigma_px=0.3, reject_px=10.0)
    m = CrossMatches(
        b=torch.tensor([0, 0, 1, 1, 1]),
        v=torch.zeros(5, dtype=torch.long),
        seg=torch.zeros(5, dtype=torch.long),
        local=torch.zeros(5, 3),
        target=torch.zeros(5, 2),
        arms=torch.tensor([4, 4, 4, 3, 4]),
        confidence=torch.tensor([1.0, 1.0, 1.0, 1.0, 0.0]),
    )
    r = torch.tensor([[0.0, 0.0], [6.0, 8.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    w = cross_weights(r, m, cfg)
    # (edge noise / cross noise)^2; 0 at the 10 px cut; a T half as precise: a quarter; no confidence: 0
    np.testing.assert_allclose(w.numpy(), [4.0, 0.0, 4.0, 1.0, 0.0], rtol=1e-6)
    w = cross_weights(r, m, cfg, torch.tensor([0.6, 0.1]))  # the edges' robust scale per item, floored at 0.3 px
    np.testing.assert_allclose(w[[0, 2]].numpy(), [16.0, 4.0], rtol=1e-6)


def test_the_noise_figures_are_the_detectors(walk_crosses):
    """``sigma_cross_px`` and ``sigma_tee_px`` are the detector's RMS error per axis on the rendered walk (30 %)."""
    from suittrack.track.cross_labels import label_frame, label_matches

    w = walk_crosses
    m = label_matches(label_frame(w.detections, w.true, w.table), w.detections, w.table)
    F = w.frames[m.b, m.seg]
    X = (F[:, :3, :3] @ m.local[:, :, None])[..., 0] + F[:, :3, 3]
    err = w.cams.project_sites(X, m.v)[0] - m.target
    inlier = err.norm(dim=-1) < 1.5
    cfg = CrossRowConfig()
    rmss = []
    for arms, sigma in ((4, cfg.sigma_cross_px), (3, cfg.sigma_tee_px)):
        e = err[inlier & (m.arms == arms)]
        rms = float(e.square().mean().sqrt())
        print(f"\n{arms} arms: {len(e)} labelled crosses, RMS error per axis {rms:.3f} px (config {sigma} px)")
        rmss.append((rms, sigma))
    assert all(abs(rms - sigma) <= 0.3 * sigma for rms, sigma in rmss)


def test_bad_matches_are_one_error():
    body = build_humanoid()
    cams = Cameras.ring(2, 4.0, 1.2)
    m = CrossMatches(
        torch.zeros(3, dtype=torch.long),
        torch.zeros(3, dtype=torch.long),
        torch.zeros(3, dtype=torch.long),
        torch.zeros(3, 2),
        torch.zeros(3, 2),
        torch.full((3,), 4),
        torch.ones(3),
    )
    chain = body.skeleton.segment_transforms_and_twists(body.skeleton.rest_pose()[None])
    with pytest.raises(SuitTrackError, match=r"cross matches: expected local \(M, 3\) and target \(M, 2\)"):
        cross_rows(cams, chain, m, body.skeleton.dof_mask())


def test_rows_are_the_edge_sites_rows_along_any_normal(scene):
    """Projected on a unit normal, a cross's residual and Jacobian are the solver's own edge-site row at that point
    with that normal (the same chain, eq. 3 and eq. 4, compiled or not)."""
    from suittrack.track.config import TrackerConfig
    from suittrack.track.sites import SiteTable
    from suittrack.track.solver import Matches, _residuals

    body, cams, pose, m = scene
    sk = body.skeleton
    chain = sk.segment_transforms_and_twists(pose)
    r, J = cross_residuals(cams, chain, m, sk.dof_mask())
    angle = torch.linspace(0, 6.0, len(m), dtype=torch.float64)
    n = torch.stack([angle.cos(), angle.sin()], dim=1)
    table = SiteTable(body, cams, TrackerConfig(), torch.float64, "cpu")
    edge = Matches(b=m.b, v=m.v, seg=m.seg, local=m.local, normal=n, target=m.target)
    r_edge, J_edge = _residuals(table, edge, chain, table.dof_mask[m.seg], True)
    np.testing.assert_allclose((r * n).sum(-1).numpy(), r_edge.numpy(), atol=1e-9)
    np.testing.assert_allclose((J * n[:, :, None]).sum(1).numpy(), J_edge.numpy(), atol=1e-7)
