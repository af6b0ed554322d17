"""Automatic initialisation (suittrack.initialize) and the tracker app's init=auto and loss recovery."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from suittrack.acquire.crosses import detect_crosses
from suittrack.apps.track import TrackApp, track_folder
from suittrack.initialize import InitConfig, auto_init, fit_chain_to_points, visual_hull
from suittrack.initialize.chamfer import ChamferFit, surface_samples
from suittrack.initialize.grid_score import explained_crosses, refine_on_grid, turned
from suittrack.initialize.limb_search import limb_hypotheses, limb_search
from suittrack.initialize.limbs import angle_grid, limbs, search_dofs
from suittrack.io.dataset import load_sequence
from suittrack.track.config import SolveConfig, TrackerConfig

FAST = TrackerConfig.from_dict({"solve": {"rounds": 2, "gn_iters": 2}})
CONFIGS = Path(__file__).resolve().parents[2] / "suittrack" / "configs"


def _mpjpe_mm(model, pose, joints) -> float:
    est = model.skeleton.point_positions(torch.as_tensor(pose, dtype=torch.float64)).numpy()
    return float(np.linalg.norm(est - joints, axis=-1).mean() * 1e3)


def _surface_world(model, pose: np.ndarray, step: float) -> np.ndarray:
    seg, local = surface_samples(model, step)
    frames = model.skeleton.segment_transforms(torch.as_tensor(pose, dtype=torch.float64)).numpy()
    return np.einsum("nij,nj->ni", frames[seg, :3, :3], local) + frames[seg, :3, 3]


def test_visual_hull_contains_the_body_and_is_tight(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    cfg = InitConfig()
    surface, occupied = visual_hull(seq.cameras, seq.read_frame(0), cfg.voxel_m, cfg.volume)
    truth = _surface_world(seq.body, seq.gt["pose"][0], 0.03)
    # every true surface point has an occupied voxel within a voxel diagonal; the hull is a body, not the room
    d = np.sqrt(((truth[:, None] - occupied[None]) ** 2).sum(-1)).min(axis=1)
    assert np.percentile(d, 95) < cfg.voxel_m * 1.8, np.percentile(d, 95)
    volume = len(occupied) * cfg.voxel_m**3
    assert 0.04 < volume < 0.3, volume
    assert len(surface) < len(occupied)


@pytest.mark.parametrize(
    "heading_deg", [pytest.param(0.0, marks=pytest.mark.slow), 130.0, pytest.param(250.0, marks=pytest.mark.slow)]
)
def test_chamfer_fit_finds_a_posed_body_at_any_heading(suit_model, heading_deg):
    """Points on the surface of a walking pose (noise, 20 % outliers): one of the best fit and its turn by 180
    degrees (the suit is nearly symmetric front to back; the tracker's refinement chooses) is within 30 mm."""
    sk = suit_model.skeleton
    idx = {n: i for i, n in enumerate(sk.dof_names)}
    pose = np.zeros(sk.num_dofs)
    yaw = math.radians(heading_deg)
    pose[0:3] = [0.3, -0.2, 0.95]
    pose[5] = yaw
    for name, value in {
        "hip_l_flex": 0.4,
        "hip_r_flex": -0.25,
        "knee_l_flex": 0.2,
        "knee_r_flex": 0.6,
        "shoulder_l_flex": -0.3,
        "shoulder_r_flex": 0.35,
        "elbow_l_flex": 0.5,
        "elbow_r_flex": 0.3,
        "shoulder_l_abd": 0.2,
        "shoulder_r_abd": 0.2,
    }.items():
        pose[idx[name]] = value
    rng = np.random.default_rng(1)
    pts = _surface_world(suit_model, pose, 0.05)
    pts = pts[rng.choice(len(pts), 400, replace=False)] + rng.normal(0, 0.008, (400, 3))
    outliers = pts[:80] + rng.normal(0, 0.15, (80, 3))
    fits, cost = fit_chain_to_points(suit_model, np.concatenate([pts, outliers]), InitConfig())
    assert torch.all(cost[:-1] <= cost[1:])
    joints = sk.point_positions(torch.as_tensor(pose)).numpy()
    errors = [_mpjpe_mm(suit_model, q, joints) for q in (fits[0], turned(suit_model, fits[0]))]
    assert min(errors) < 30.0, errors


def test_auto_init_on_a_rendered_frame(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    res = auto_init(seq.body, seq.cameras, seq.read_frame(2), InitConfig())
    assert res.ok, res.reason
    assert _mpjpe_mm(seq.body, res.pose, seq.gt["joints"][2]) < 30.0
    assert res.good_fraction > 0.6 and res.candidates >= 2 and res.score == max(res.explained)


@pytest.mark.slow
def test_auto_init_tells_the_turning_body_from_its_back(tmp_path):
    """paper_turn's first frame (the README's init=auto row): the refinement's wide pass searches the whole
    translation grid. Searched coarse to fine (2 cm, then 1 cm) it sent the body's true heading astray and the turn
    by 180 degrees won (326 mm)."""
    from synth.generate import generate
    from tests.conftest import compose_synth

    cfg = compose_synth(
        ["motion=turn", "motion.angle_deg=90", "frames=1", f"out={tmp_path / 'turn'}", "progress=false"]
    )
    seq = load_sequence(generate(cfg))
    frame = seq.read_frame_masked(0)
    res = auto_init(seq.body, seq.cameras, frame.images, InitConfig(), None, frame.valid)
    assert res.ok, res.reason
    assert _mpjpe_mm(seq.body, res.pose, seq.gt["joints"][0]) < 5.0


def test_cost_of_one_limb_moving_equals_the_full_cost(suit_model):
    rng = np.random.default_rng(3)
    pose = suit_model.skeleton.rest_pose(torch.float64)
    pose[2] = 0.95
    cloud = _surface_world(suit_model, pose.numpy(), 0.05) + rng.normal(0, 0.03, (1, 3))
    fitter = ChamferFit(suit_model, cloud[rng.choice(len(cloud), 300, replace=False)], 0.05)
    for segments, dofs in limbs(suit_model):
        hyps = angle_grid(suit_model, pose, dofs[:2], 40.0)
        np.testing.assert_allclose(
            fitter.cost_moving(hyps, segments, 0.04, chunk=7), fitter.cost(hyps, 0.04), rtol=1e-12
        )


def test_limb_search_grids_swing_the_upper_and_the_lower_limb(suit_model):
    sk = suit_model.skeleton
    idx = {n: i for i, n in enumerate(sk.dof_names)}
    pose = sk.rest_pose(torch.float64)
    pose[[idx["elbow_r_flex"], idx["knee_l_flex"]]] = 0.8
    names = {}
    for segments, dofs in limbs(suit_model):
        sets = search_dofs(suit_model, pose, segments, dofs)
        names[sk.segments[segments[0]].name] = [sorted(sk.dof_names[d] for d in g) for g in sets]
    assert len(names) == 4 and all(len(sets) == 2 and len(sets[0]) == 3 for sets in names.values())
    lower = sorted(sets[1] for sets in names.values())
    assert lower == [
        ["elbow_l_flex", "shoulder_l_twist"],
        ["elbow_r_flex", "shoulder_r_twist"],
        ["hip_l_rot", "knee_l_flex"],
        ["hip_r_rot", "knee_r_flex"],
    ], names


@pytest.mark.slow  # 70-100 s on 2 cores: the default run stays under 10 minutes (-m slow runs it)
def test_limb_search_puts_a_wrong_arm_right(tiny_dataset):
    """A pose with the right arm swung forward and bent, refined by the tracker (which keeps the arm on the wrong
    grid lines), is put right by the limb search: the arm's joints within 30 mm, more crosses explained."""
    seq = load_sequence(tiny_dataset)
    sk, images, valid = seq.body.skeleton, seq.read_frame(2), np.ones(len(seq.cameras), bool)
    idx = {n: i for i, n in enumerate(sk.dof_names)}
    cfg = InitConfig()
    wrong = torch.as_tensor(seq.gt["pose"][2], dtype=torch.float64).clone()
    wrong[idx["shoulder_r_flex"]] += 1.4
    wrong[idx["elbow_r_flex"]] += 1.0
    base = TrackerConfig(solve=SolveConfig(prior="none", prior_weight=cfg.prior_weight))
    cand, out = refine_on_grid(seq.body, seq.cameras, images, valid, wrong[None], base, cfg, 0)
    arm = [sk.point_names.index(n) for n in ("elbow_r", "wrist_r")]
    truth = seq.gt["joints"][2][arm]

    def arm_error(q: torch.Tensor) -> np.ndarray:
        return np.linalg.norm(sk.point_positions(q.double()).numpy()[arm] - truth, axis=-1)

    assert arm_error(cand[0]).max() > 0.1, "the tracker alone must not fix this arm"
    detections = [detect_crosses(im).xy for im in images]
    score = int(explained_crosses(seq.body, seq.cameras, detections, valid, cand.double(), cfg)[0])
    surface, _ = visual_hull(seq.cameras, images, cfg.voxel_m, cfg.volume)
    stats = {key: float(getattr(out, key)[0]) for key in ("status", "good_fraction", "residual")}
    found = limb_search(
        seq.body, seq.cameras, images, valid, detections, surface[::2], cand[0], score, stats, base, cfg
    )
    assert found.score > score and len(found.explained) > 0
    assert arm_error(found.pose).max() < 0.03, arm_error(found.pose)
    assert found.stats["status"] == 0


def test_auto_init_on_noise_fails_cleanly(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    noise = np.random.default_rng(0).integers(0, 256, seq.read_frame(0).shape).astype(np.uint8)
    res = auto_init(seq.body, seq.cameras, noise, InitConfig())
    assert not res.ok and res.pose is None and res.reason
    one_view = np.zeros(len(seq.cameras), bool)
    one_view[0] = True
    res = auto_init(seq.body, seq.cameras, seq.read_frame(0), InitConfig(), valid=one_view)
    assert not res.ok and "usable views" in res.reason


def test_init_config_rejects_unknown_options():
    from suittrack.errors import SuitTrackError

    with pytest.raises(SuitTrackError, match="init: unknown option"):
        InitConfig.from_dict({"yaw_step": 3})
    assert InitConfig.from_dict({"volume": [-1, 1, -1, 1, 0, 2]}).volume == (-1.0, 1.0, -1.0, 1.0, 0.0, 2.0)


@pytest.mark.slow  # 70-100 s on 2 cores: the default run stays under 10 minutes (-m slow runs it)
def test_track_init_auto_and_default_without_ground_truth(tmp_path, tiny_dataset):
    one_round = InitConfig(limb_rounds=1)
    metrics = track_folder(
        TrackApp(tiny_dataset, tmp_path / "auto", FAST, init="auto", video=False, progress=False, auto=one_round)
    )
    assert metrics["init"] == "auto" and metrics["initialisations"][0]["ok"]
    assert metrics["initialisations"][0]["mpjpe_mm"] < 30.0
    assert metrics["mpjpe_mm"] < 15.0 and metrics["frames_lost"] == 0
    # a folder without gt.npz defaults to init=auto
    data = tmp_path / "nogt"
    shutil.copytree(tiny_dataset, data)
    (data / "gt.npz").unlink()
    track_folder(TrackApp(data, tmp_path / "nogt_out", FAST, video=False, progress=False, auto=one_round))
    saved = json.loads((tmp_path / "nogt_out" / "metrics.json").read_text())
    assert saved["init"] == "auto" and saved["initialisations"][0]["ok"]


def test_a_frame_of_pure_noise_is_lost_and_tracking_recovers(tmp_path, tiny_dataset):
    data = tmp_path / "data"
    shutil.copytree(tiny_dataset, data)
    rng = np.random.default_rng(0)
    for png in sorted(data.glob("frames/*/000001.png")):
        h, w = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).shape
        cv2.imwrite(str(png), rng.integers(0, 256, (h, w), dtype=np.uint8))
    metrics = track_folder(TrackApp(data, tmp_path / "out", FAST, video=False, progress=False))
    per_frame = metrics["mpjpe_per_frame_mm"]
    assert metrics["status"][1] == 1, "the noise frame must be reported lost"
    assert [e["frame"] for e in metrics["initialisations"]][:1] == [1] and not metrics["initialisations"][0]["ok"]
    assert max(per_frame[2:]) < 15.0, per_frame


def test_limb_search_has_nothing_to_do_on_a_rigid_body():
    """A one-segment body has no limbs: no hypotheses, and the search returns the pose it was given."""
    import yaml

    from suittrack.body.build import build_body

    body = build_body(yaml.safe_load((CONFIGS / "body" / "rigid_cylinder.yaml").read_text()))
    pose = body.skeleton.rest_pose(torch.float64)
    fitter = ChamferFit(body, np.random.default_rng(0).normal(size=(50, 3)) * 0.1, 0.05)
    assert limbs(body) == [] and limb_hypotheses(body, fitter, pose, InitConfig()).shape == (0, 6)
    found = limb_search(body, None, None, None, [], fitter.points.numpy(), pose, 7, {"status": 0.0}, {}, InitConfig())
    assert found.pose is pose and found.score == 7 and found.explained == []


def test_surface_samples_cover_a_box_all_round():
    """The chamfer fit's samples of a box: on its faces, about ``step`` apart all round its 1 m perimeter (a
    cylinder's count would give 2 pi max(ax, ay) = 0.94 m)."""
    from suittrack.body.build import build_body

    body = build_body({"type": "rigid_box"})
    seg, local = surface_samples(body, 0.02)
    shape = body.suit.segments[0].shape
    ax, ay, _, _ = shape.radii(local[:, 2])
    assert (seg == 0).all() and np.allclose(np.maximum(np.abs(local[:, 0]) / ax, np.abs(local[:, 1]) / ay), 1.0)
    ring = local[np.isclose(local[:, 2], local[0, 2])]
    assert len(ring) == 50  # 1 m / 2 cm
    gaps = np.linalg.norm(np.diff(np.concatenate([ring, ring[:1]]), axis=0), axis=1)
    assert gaps.max() <= 0.0201
