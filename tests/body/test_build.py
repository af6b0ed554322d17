"""Body models from configs: the humanoid unchanged, the rigid cylinder and box, a general tree (boxes and cylinders
mixed), a file, and bad configs."""

import hashlib
import json
import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from suittrack.body.build import build_body
from suittrack.body.humanoid import build_humanoid
from suittrack.body.model import BodyModel, load_body, save_body
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR

# sha256 of the body.json that main's generator (commit 02a19e1, before the body builder) writes for
# suittrack/configs/body/suit.yaml and suittrack/configs/body/subject2.yaml
_SUIT_SHA = "fcecafe47eb958383e44f13375dcf1fef76f6825597d95f72965eff6dd67718f"
_SUBJECT2_SHA = "920f5ec973845709ea6f9adc5b7a6e4dfa36ca9948e995e257ef4e0fed2f14bb"


def _body_config(name: str) -> dict:
    return OmegaConf.to_container(OmegaConf.load(CONFIG_DIR / "body" / f"{name}.yaml"), resolve=True)


@pytest.mark.parametrize("name, sha", [("suit", _SUIT_SHA), ("subject2", _SUBJECT2_SHA)])
def test_humanoid_body_json_is_byte_identical(tmp_path, name, sha):
    save_body(build_body(_body_config(name)), tmp_path / "body.json")
    assert hashlib.sha256((tmp_path / "body.json").read_bytes()).hexdigest() == sha
    assert (
        build_body({"type": "humanoid", **_body_config(name)}).to_dict() == build_humanoid(_body_config(name)).to_dict()
    )
    assert build_body(None).to_dict() == build_humanoid().to_dict()


def test_rigid_cylinder_from_its_config(tmp_path):
    model = build_body(_body_config("rigid_cylinder"))
    sk, seg = model.skeleton, model.suit.segments[0]
    assert model.name == "rigid_cylinder" and model.num_dofs == 6 and sk.segment_names == ["cylinder"]
    assert sk.dof_names == ["root_tx", "root_ty", "root_tz", "root_rx", "root_ry", "root_rz"]
    assert np.allclose(seg.shape.profile, [[-0.3, 0.15, 0.15], [0.3, 0.15, 0.15]])
    assert np.allclose(seg.grid.rings, -0.275 + 0.05 * np.arange(12)) and seg.grid.line_width == 0.012
    assert np.allclose(seg.grid.meridians, np.arange(16) * math.pi / 8)
    # centre, top and bottom on the axis: rotated 90 degrees about x and moved, the top points along -y
    pose = torch.tensor([1.0, 2.0, 3.0, math.pi / 2, 0.0, 0.0], dtype=torch.float64)
    assert sk.point_names == ["centre", "top", "bottom"]
    assert torch.allclose(
        sk.point_positions(pose), torch.tensor([[1.0, 2, 3], [1, 1.7, 3], [1, 2.3, 3]], dtype=torch.float64)
    )
    # body.json round trip, also through type: file
    save_body(model, tmp_path / "body.json")
    again = build_body({"type": "file", "path": str(tmp_path / "body.json")})
    assert again.to_dict() == model.to_dict() == load_body(tmp_path / "body.json").to_dict()
    assert json.loads((tmp_path / "body.json").read_text())["root"] == {"dof": 6, "transform": None}


def test_rigid_cylinder_fixed_root_and_elliptic():
    model = build_body({"type": "rigid_cylinder", "radius": [0.2, 0.1], "root_dof": 0, "rings": 3, "ring_spacing": 0.2})
    assert model.num_dofs == 0 and np.allclose(model.suit.segments[0].grid.rings, [-0.2, 0.0, 0.2])
    assert np.allclose(model.suit.segments[0].shape.profile[:, 1:], [[0.2, 0.1], [0.2, 0.1]])


def test_rigid_box_from_its_config(tmp_path):
    model = build_body(_body_config("rigid_box"))
    sk, seg = model.skeleton, model.suit.segments[0]
    assert model.name == "rigid_box" and model.num_dofs == 6 and sk.segment_names == ["box"]
    assert seg.shape.kind == "box" and np.allclose(seg.shape.profile, [[-0.25, 0.15, 0.1], [0.25, 0.15, 0.1]])
    assert np.allclose(seg.grid.rings, -0.225 + 0.05 * np.arange(10)) and seg.grid.line_width == 0.012
    assert np.allclose(seg.grid.meridians, np.radians(9.0 + 18.0 * np.arange(20)))
    # 5 cm apart along the 1 m perimeter; every corner midway between two meridians (2.5 cm from each)
    corners = np.degrees(seg.shape.corner_phi(0.0))
    gaps = np.abs(corners[:, None] - np.degrees(seg.grid.meridians)[None]).min(1)
    assert np.allclose(gaps, 9.0)
    assert sk.point_names == ["centre", "top", "bottom"]
    pose = torch.tensor([1.0, 2.0, 3.0, math.pi / 2, 0.0, 0.0], dtype=torch.float64)
    assert torch.allclose(
        sk.point_positions(pose), torch.tensor([[1.0, 2, 3], [1, 1.75, 3], [1, 2.25, 3]], dtype=torch.float64)
    )
    save_body(model, tmp_path / "body.json")
    assert build_body({"type": "file", "path": str(tmp_path / "body.json")}).to_dict() == model.to_dict()
    fixed = build_body({"type": "rigid_box", "size": [0.4, 0.4, 0.2], "rings": 3, "ring_spacing": 0.05, "root_dof": 0})
    assert fixed.num_dofs == 0 and np.allclose(
        fixed.suit.segments[0].shape.profile, [[-0.1, 0.2, 0.2], [0.1, 0.2, 0.2]]
    )


def test_a_tree_of_boxes_and_cylinders(tmp_path):
    grid = {"rings": 3, "ring_spacing": 0.1, "meridians": 8, "line_width": 0.01}
    model = build_body(
        {
            "type": "segments",
            "name": "lamp",
            "segments": [
                {"name": "base", "shape": {"type": "box", "half_width": [0.2, 0.1], "height": [0, 0.3]}, "grid": grid},
                {
                    "name": "pole",
                    "parent": "base",
                    "origin": [0, 0, 0.3],
                    "joint": {"name": "swivel", "axes": [[0, 0, 1]]},
                    "shape": {"radius": 0.03, "height": 0.5},
                    "grid": grid,
                },
                {
                    "name": "head",
                    "parent": "pole",
                    "origin": [0, 0, 0.8],
                    "joint": {"name": "nod", "axes": [[0, 1, 0]]},
                    "shape": {"type": "box", "profile": [[0, 0.08, 0.06], [0.2, 0.04, 0.06]]},
                    "grid": grid,
                },
            ],
        }
    )
    assert [s.shape.kind for s in model.suit.segments] == ["box", "cylinder", "box"]
    assert np.allclose(model.suit.segments[0].shape.profile, [[0, 0.2, 0.1], [0.3, 0.2, 0.1]])
    assert model.num_dofs == 8 and model.skeleton.dof_names[6:] == ["swivel_0", "nod_0"]
    save_body(model, tmp_path / "lamp.json")
    back = load_body(tmp_path / "lamp.json")
    assert back.to_dict() == model.to_dict() and [s.shape.kind for s in back.suit.segments] == [
        "box",
        "cylinder",
        "box",
    ]


def test_general_tree_with_a_two_axis_joint(tmp_path):
    cfg = {
        "type": "segments",
        "name": "arm",
        "root": {"dof": 0, "position": [0.0, 0.0, 1.0]},
        "segments": [
            {
                "name": "base",
                "shape": {"radius": 0.05, "height": 0.4},
                "grid": {"rings": 4, "ring_spacing": 0.1, "meridians": 6, "line_width": 0.01},
            },
            {
                "name": "link",
                "parent": "base",
                "origin": [0.0, 0.0, 0.4],
                "joint": {"name": "wrist", "axes": [[0, 0, 1], [0, 2, 0]], "limits_deg": [[-90, 90], [-45, 45]]},
                "shape": {"profile": [[0.0, 0.04, 0.03], [0.3, 0.03, 0.02]]},
                "grid": {"rings": [0.05, 0.15, 0.25], "meridians": [0, 90, 180, 270], "line_width": 0.01},
            },
        ],
        "points": {"tip": {"segment": "link", "local": [0.0, 0.0, 0.3]}},
    }
    model = build_body(cfg)
    sk = model.skeleton
    assert sk.dof_names == ["wrist_0", "wrist_1"] and sk.num_dofs == 2
    assert np.allclose(sk.limits, np.radians([[-90, 90], [-45, 45]]))
    assert np.allclose(model.suit.segments[1].grid.meridians, np.radians([0, 90, 180, 270]))
    # the tip at rest: root at z = 1, joint at 0.4 up the base, 0.3 further
    assert torch.allclose(
        sk.point_positions(torch.zeros(2, dtype=torch.float64)), torch.tensor([[0.0, 0, 1.7]], dtype=torch.float64)
    )
    # 90 degrees about the (normalised) y axis through the wrist: the link points along +x
    tip = sk.point_positions(torch.tensor([0.0, math.pi / 4], dtype=torch.float64))
    assert torch.allclose(
        tip, torch.tensor([[0.3 * math.sin(math.pi / 4), 0, 1.4 + 0.3 * math.cos(math.pi / 4)]], dtype=torch.float64)
    )
    save_body(model, tmp_path / "arm.json")
    assert load_body(tmp_path / "arm.json").to_dict() == model.to_dict()


@pytest.mark.parametrize(
    "cfg, needle",
    [
        ({"type": "box"}, "body.type: expected one of humanoid, rigid_cylinder, rigid_box, segments, file, got 'box'"),
        ({"type": "rigid_cylinder", "radus": 0.1}, "body: unknown key(s) ['radus']"),
        ({"type": "rigid_cylinder", "rings": 20}, "20 rings every 0.05 m do not fit"),
        ({"type": "rigid_cylinder", "height": -1}, "radius and height must be > 0"),
        ({"type": "rigid_cylinder", "root_dof": 3}, "body.root_dof: expected 6 (free) or 0"),
        ({"type": "file"}, "body.path: a body.json is required"),
        ({"type": "file", "path": "/nonexistent/body.json"}, "/nonexistent/body.json: body model file not found"),
        ({"type": "segments", "segments": []}, "body.segments: expected a non-empty list"),
        (
            {"type": "segments", "segments": [{"name": "a", "shape": {"radius": 0.1, "height": 0.5}}]},
            "body.segments[0]: missing 'grid'",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"type": "sphere", "radius": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].shape.type: expected 'cylinder' (tapered elliptic cylinder) or 'box'",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"type": "box", "radius": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].shape.radius: not a field of a box (give half_width, or profile)",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"radius": 0.1, "half_width": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].shape.half_width: not a field of a cylinder",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"type": "box", "half_width": [0.1, 0.2, 0.3], "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].shape: half_width: a number or [ax, ay]",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"type": "box", "profile": [[0, 0.1, 0.1], [0.2, 0.1, 0.1], [0.3, 0.1, 0.1]]},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0]: shape.profile: a box has exactly 2 knots",
        ),
        ({"type": "rigid_box", "size": [0.3, 0.2]}, "body.size: expected the box's side lengths [x, y, z] > 0 metres"),
        ({"type": "rigid_box", "size": [0.3, -0.2, 0.5]}, "body.size: expected the box's side lengths"),
        ({"type": "rigid_box", "rings": 12}, "body.rings: 12 rings every 0.05 m do not fit on a box 0.5 m high"),
        ({"type": "rigid_box", "radius": 0.1}, "body: unknown key(s) ['radius']"),
        ({"type": "rigid_box", "root_dof": 1}, "body.root_dof: expected 6 (free) or 0"),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "shape": {"radius": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 2, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].grid: grid.meridians: expected >= 3",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "parent": "b",
                        "shape": {"radius": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body: skeleton: exactly one root segment",
        ),
        (
            {
                "type": "segments",
                "segments": [
                    {
                        "name": "a",
                        "origin": [0, 0],
                        "shape": {"radius": 0.1, "height": 0.5},
                        "grid": {"rings": 2, "ring_spacing": 0.1, "meridians": 4, "line_width": 0.01},
                    }
                ],
            },
            "body.segments[0].origin: expected 3 finite numbers",
        ),
        (
            {"type": "segments", "root": {"dof": 6, "position": [0, 0, 1]}, "segments": [{"name": "a"}]},
            "body.root: position and rotation_deg are for a fixed root",
        ),
        ({"suit_height": 2.0}, "body config: unknown key 'suit_height'"),
    ],
)
def test_bad_config_is_one_clear_error(cfg, needle):
    with pytest.raises(SuitTrackError) as err:
        build_body(cfg)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_body_model_from_the_generator_config_groups():
    from tests.conftest import compose_synth

    cfg = compose_synth(["body=rigid_cylinder", "body.meridians=12"])
    model = build_body(OmegaConf.to_container(cfg.body, resolve=True))
    assert len(model.suit.segments[0].grid.meridians) == 12
    assert isinstance(build_body(OmegaConf.to_container(compose_synth([]).body, resolve=True)), BodyModel)
