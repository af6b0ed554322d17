"""The arms the bootstrap places from the template: their lengths chosen by their support in the images, on a
rendered capture of a person whose arms are longer than the template's proportions say (``body=subject2``)."""

from __future__ import annotations

import numpy as np
import pytest

from suittrack.acquire.arm_scale import arm_support, bootstrap_with_arm_scale
from suittrack.acquire.bootstrap import build_bootstrap_model
from suittrack.acquire.crosses import detect_crosses
from suittrack.acquire.match_config import MatchConfig
from suittrack.acquire.matching import reconstruct
from suittrack.acquire.model_config import ModelConfig
from suittrack.io.dataset import load_sequence
from tests.conftest import compose_synth

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def subject2(tmp_path_factory):
    """subject2's calibration pose seen by the six-camera ring: the sequence, its detections and the bootstrap's
    matched crosses (default matching)."""
    from synth.generate import generate

    path = generate(
        compose_synth(
            [
                "motion=calibration",
                "rig=ring6",
                "frames=1",
                "body=subject2",
                f"out={tmp_path_factory.mktemp('arms') / 'subject2'}",
                "progress=false",
            ]
        )
    )
    seq = load_sequence(path)
    images = [seq.read_view(v, 0) for v in range(seq.num_views)]
    detections = [detect_crosses(im) for im in images]
    match = MatchConfig(max_epipolar_px=1.0, max_reproj_px=1.5, min_link_support=2)  # the acquire config's
    return seq, detections, reconstruct(seq.cameras, images, detections, match)


def _arm_error_mm(am, seq) -> float:
    """The largest error of the model's elbows and wrists at its calibration pose, millimetres."""
    import torch

    names = ["elbow_l", "elbow_r", "wrist_l", "wrist_r"]
    J = am.model.skeleton.point_positions(torch.as_tensor(am.pose, dtype=torch.float64)).numpy()
    mine = J[[am.model.skeleton.point_names.index(n) for n in names]]
    true = seq.gt["joints"][0][[seq.body.skeleton.point_names.index(n) for n in names]]
    return float(np.linalg.norm(mine - true, axis=1).max() * 1e3)


def test_longer_arms_are_found_by_their_support(subject2):
    seq, detections, boot = subject2
    cfg = ModelConfig(min_component=1)
    plain = build_bootstrap_model(boot.points, boot.links, cfg, (1.0, 1.0))
    chosen = bootstrap_with_arm_scale(boot.points, boot.links, seq.cameras, detections, cfg)
    # subject2's upper arms are 0.31 / 0.49 of its torso against the template's 0.29 / 0.52 (x 1.146), its forearms
    # 0.27 / 0.49 against 0.26 / 0.52 (x 1.10); chosen: (1.15, 1.05) (the labelled passes then measure the arms:
    # the acquisition's joints max 71.4 -> 4.3 mm)
    up, fore = chosen.info["arm_scale"]
    assert 1.05 <= up <= 1.2 and 1.0 <= fore <= 1.15
    assert arm_support(chosen, seq.cameras, detections, cfg) > arm_support(plain, seq.cameras, detections, cfg)
    assert _arm_error_mm(chosen, seq) < 0.6 * _arm_error_mm(plain, seq)


def test_no_candidates_is_the_plain_bootstrap(subject2):
    seq, detections, boot = subject2
    cfg = ModelConfig(min_component=1, arm_scales=())
    am = bootstrap_with_arm_scale(boot.points, boot.links, seq.cameras, detections, cfg)
    assert "arm_scale" not in am.info
