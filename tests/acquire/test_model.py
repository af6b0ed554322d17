"""Model building from 3-D crosses of the calibration pose: exact inputs give the true suit back."""

import numpy as np
import pytest
import torch

from suittrack.acquire.model import CrossLabels, ModelConfig, build_model, calibration_pose, fit_pose
from suittrack.acquire.pipeline import grid_links, model_crosses
from suittrack.body.humanoid import build_humanoid
from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras


def _subject(height=1.68):
    """A person unlike the template (the default suit): other proportions."""
    return build_humanoid(
        {
            "name": "s2",
            "height": height,
            "lengths": {
                "torso": 0.49,
                "thigh": 0.46,
                "shank": 0.44,
                "upperarm": 0.31,
                "forearm": 0.27,
                "hip_width": 0.20,
                "shoulder_width": 0.43,
                "shoulder_drop": 0.06,
                "pelvis_below": 0.11,
            },
        }
    )


def _capture(body, heading_deg=0.0, min_cos=0.2):
    """World crosses of the calibration pose that a ring of six cameras sees, and their true links."""
    cfg = ModelConfig()
    pose = calibration_pose(body, cfg, np.radians(heading_deg), root=np.array([0.1, -0.2, 0.95]))
    X = model_crosses(body, pose)
    c = body.suit.crosses()
    cams = Cameras.ring(6, 3.5, [0.6, 2.2], target=(0, 0, 0.9), hfov_deg=50).to(dtype=torch.float64)
    vis = visible_points(
        body,
        torch.as_tensor(pose),
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
        min_cos=min_cos,
    ).numpy()
    keep = np.nonzero(vis.sum(axis=0) >= 2)[0]
    obs = np.zeros((len(keep), 1), np.int64)  # one fake view that links every true neighbour pair
    obs[:, 0] = np.arange(len(keep))

    class _Det:
        xy = np.zeros((len(keep), 2))
        links = np.zeros((0, 2), np.int64)

    links = grid_links(c["segment"][keep], c["ring"][keep], c["meridian"][keep], obs, body, [_Det()])
    assert len(links) == 0  # no 2-D evidence yet: now give every true neighbour pair
    counts = [len(s.grid.meridians) for s in body.suit.segments]
    key = {
        (int(s), int(r), int(m)): i
        for i, (s, r, m) in enumerate(zip(c["segment"][keep], c["ring"][keep], c["meridian"][keep]))
    }
    pairs = []
    for (s, r, m), i in key.items():
        for nb in ((s, r, (m + 1) % counts[s]), (s, r + 1, m)):
            if nb in key:
                pairs.append((i, key[nb]))
    return X[keep], np.array(pairs), pose, {k: c[k][keep] for k in ("segment", "ring", "meridian")}


@pytest.mark.parametrize("labelled", [False, True])
def test_model_from_exact_crosses_of_another_person(labelled):
    body = _subject()
    points, links, pose, labels = _capture(body)
    am = build_model(points, links, ModelConfig(), CrossLabels(**labels) if labelled else None)
    assert am.info["forward_from"] == "elbows" and not am.info["weak_segments"]
    J = am.model.skeleton.point_positions(torch.as_tensor(am.pose)).numpy()
    Jt = body.skeleton.point_positions(torch.as_tensor(pose)).numpy()
    err = np.linalg.norm(J - Jt, axis=1) * 1e3
    print(
        f"labelled={labelled}: joint errors mm max {err.max():.2f}, mean {err.mean():.2f}; "
        f"margin {am.margin * 1e3:.2f} mm"
    )
    assert err.max() < 5.0, dict(zip(body.skeleton.point_names, err.round(1)))
    for a, t in zip(am.model.suit.segments, body.suit.segments):
        assert abs(a.shape.h_range[1] - t.shape.h_range[1]) < 0.005, a.name
        # the rings and meridians that were seen, where the true ones are
        near = np.abs(a.grid.rings[:, None] - t.grid.rings[None]).min(axis=1)
        assert near.max() < (0.006 if a.name.startswith("thigh") else 0.004), (
            a.name,
            near,
        )  # hips: template proportion
        dphi = np.abs(np.angle(np.exp(1j * (a.grid.meridians[:, None] - t.grid.meridians[None])))).min(axis=1)
        assert np.degrees(dphi).max() < 3.0, (a.name, np.degrees(dphi))
        assert len(a.grid.meridians) == len(t.grid.meridians), a.name
        h = a.grid.rings
        dr = np.abs(np.mean(a.shape.radii(h)[:2], axis=0) - np.mean(t.shape.radii(h)[:2], axis=0))
        # the torso's lowest ring is seen only between the thighs' tops: its width comes from the rings above
        assert np.median(dr) < 0.003 and dr.max() < (0.012 if a.name == "torso" else 0.006), (a.name, dr.round(4))
    # the model's crosses at its pose are the true ones
    X = model_crosses(am.model, am.pose)
    d = np.linalg.norm(points[:, None] - X[None], axis=-1).min(axis=1)
    assert np.median(d) < 0.002, np.median(d)


def test_person_facing_backwards_keeps_left_and_right():
    body = _subject()
    points, links, pose, _ = _capture(body, heading_deg=180.0)
    am = build_model(points, links, ModelConfig())
    J = am.model.skeleton.point_positions(torch.as_tensor(am.pose)).numpy()
    Jt = body.skeleton.point_positions(torch.as_tensor(pose)).numpy()
    assert np.linalg.norm(J - Jt, axis=1).max() < 0.006  # hand_l where hand_l is, not mirrored


def test_fit_pose_recovers_the_calibration_pose():
    body = build_humanoid()
    truth = calibration_pose(
        body, ModelConfig(shoulder_abd_deg=80, elbow_flex_deg=10), 0.4, root=np.array([0.3, 0.1, 0.9])
    )
    targets = dict(zip(body.skeleton.point_names, body.skeleton.point_positions(torch.as_tensor(truth)).numpy()))
    init = calibration_pose(body, ModelConfig(), 0.3, root=np.array([0.25, 0.15, 0.95]))
    pose, rms = fit_pose(body, targets, init)
    assert rms < 1e-6 and np.abs(pose - truth).max() < 1e-5


def test_too_few_crosses_is_one_clear_error():
    body = build_humanoid()
    points, _, _, _ = _capture(body)
    with pytest.raises(SuitTrackError, match="too few crosses|no connected piece"):
        build_model(points[:5], np.zeros((0, 2), np.int64), ModelConfig())


def test_fill_gaps_takes_the_smallest_spacing_that_fits():
    """Three meridians seen 45 degrees apart are three of eight (a far thigh seen from one side), and a missed
    ring is put back at the rings' spacing."""
    from suittrack.acquire.clusters import fill_gaps

    seen = np.radians([10.0, 55.0, 100.0])
    assert np.allclose(fill_gaps(seen, 2 * np.pi), np.radians(10.0 + 45.0 * np.arange(8)))
    assert np.allclose(fill_gaps(np.array([0.0, 0.08, 0.24, 0.32]), None), [0.0, 0.08, 0.16, 0.24, 0.32])
