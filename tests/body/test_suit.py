import json

import numpy as np
import pytest
import torch

from suittrack.body.model import load_body, save_body
from suittrack.errors import SuitTrackError
from tests.conftest import rigid_cylinder


def test_crosses_on_surface_with_outward_normals(suit_model):
    c = suit_model.suit.crosses()
    assert c["local"].shape == (len(c["segment"]), 3)
    for i, seg in enumerate(suit_model.suit.segments):
        sel = c["segment"] == i
        assert sel.sum() == len(seg.grid.rings) * len(seg.grid.meridians)
        p, n = c["local"][sel], c["normal"][sel]
        rx, ry, _, _ = seg.shape.radii(p[:, 2])
        assert np.allclose((p[:, 0] / rx) ** 2 + (p[:, 1] / ry) ** 2, 1.0)  # on the ellipse at its height
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        assert (np.einsum("ij,ij->i", n[:, :2], p[:, :2]) > 0).all()  # outward
        assert np.allclose(p[:, 2], seg.grid.rings[c["ring"][sel]])


def test_curves_sample_line_centres(suit_model):
    cv = suit_model.suit.curves(step=0.01)
    assert np.allclose(np.einsum("ij,ij->i", cv["tangent"], cv["normal"]), 0.0, atol=1e-9)
    assert np.allclose(np.linalg.norm(cv["tangent"], axis=1), 1.0)
    for i, seg in enumerate(suit_model.suit.segments):
        rings = (cv["segment"] == i) & (cv["kind"] == 0)
        assert np.allclose(cv["local"][rings, 2], seg.grid.rings[cv["line"][rings]])
        mer = (cv["segment"] == i) & (cv["kind"] == 1)
        phi = np.arctan2(
            cv["local"][mer, 1] / seg.shape.radii(cv["local"][mer, 2])[1],
            cv["local"][mer, 0] / seg.shape.radii(cv["local"][mer, 2])[0],
        )
        assert np.allclose(np.angle(np.exp(1j * (phi - seg.grid.meridians[cv["line"][mer]]))), 0.0, atol=1e-9)
        # meridians run from the first ring to the last
        assert np.isclose(cv["local"][mer, 2].min(), seg.grid.rings[0]) and np.isclose(
            cv["local"][mer, 2].max(), seg.grid.rings[-1]
        )
        # consecutive ring samples about 1 cm apart
        ring0 = cv["local"][rings & (cv["line"] == 0)]
        gaps = np.linalg.norm(np.diff(ring0, axis=0), axis=1)
        assert gaps.max() < 0.0105


def test_grid_lines_are_wide_enough_on_screen(suit_model):
    # ring5: fx = 879 px, 5 m away (up to 6.5 m): a 16 mm line is at least 2 px
    width = min(s.grid.line_width for s in suit_model.suit.segments)
    assert width * 879 / 6.5 >= 2.0


def test_body_json_round_trip(tmp_path, suit_model):
    save_body(suit_model, tmp_path / "body.json")
    back = load_body(tmp_path / "body.json")
    assert back.skeleton.dof_names == suit_model.skeleton.dof_names
    pose = torch.randn(4, 24, dtype=torch.float64) * 0.4
    assert torch.equal(back.skeleton.segment_transforms(pose), suit_model.skeleton.segment_transforms(pose))
    for a, b in zip(back.suit.crosses().values(), suit_model.suit.crosses().values()):
        assert np.array_equal(a, b)
    doc = json.loads((tmp_path / "body.json").read_text())
    assert [s["name"] for s in doc["segments"]][:3] == ["torso", "thigh_l", "thigh_r"]
    assert np.allclose(doc["segments"][3]["offset"], [0, 0, -0.43])  # knee below the hip


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["segments"][1].pop("grid"), "segments[1]: missing 'grid'"),
        (lambda d: d["segments"][2]["joint"].update(axes=[[0, 0, 2]] * 3), "unit vectors"),
        (lambda d: d["segments"][0]["shape"].update(type="sphere"), "segments[0].shape.type"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d["segments"][3].update(parent="nobody"), "parent 'nobody'"),
    ],
)
def test_malformed_body_json(tmp_path, suit_model, mutate, field):
    doc = suit_model.to_dict()
    mutate(doc)
    path = tmp_path / "body.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SuitTrackError) as err:
        load_body(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_one_segment_rigid_body():
    model = rigid_cylinder()
    assert model.num_dofs == 6 and model.skeleton.dof_names[:3] == ["root_tx", "root_ty", "root_tz"]
    p = model.skeleton.point_positions(torch.tensor([1.0, 0, 0, 0, 0, 0]))
    assert torch.allclose(p, torch.tensor([[1.0, 0, 0.3]]))
    assert len(model.suit.crosses()["local"]) == 12 * 16


# ------------------------------------------------------------------------------------------------ box segments
from suittrack.body.suit import BoxShape, CylinderShape, SegmentGrid, Suit, SuitSegment, shape_from_dict  # noqa: E402

BOXES = [
    BoxShape([[-0.25, 0.15, 0.1], [0.25, 0.15, 0.1]]),  # straight
    BoxShape([[0.0, 0.15, 0.05], [0.4, 0.05, 0.12]]),
]  # a frustum whose aspect changes


def _away_from_corners(shape, n, seed, margin=0.01):
    rng = np.random.default_rng(seed)
    lo, hi = shape.h_range
    h, phi = rng.uniform(lo, hi, 4 * n), rng.uniform(0, 2 * np.pi, 4 * n)
    keep = shape.crease_distance(h, phi) > margin
    return h[keep][:n], phi[keep][:n]


@pytest.mark.parametrize("shape", BOXES)
def test_box_surface_on_the_faces_with_face_normals(shape):
    h, phi = _away_from_corners(shape, 400, 0)
    p, n, t_phi, t_h = shape.surface(h, phi)
    ax, ay, dax, day = shape.radii(h)
    assert np.allclose(np.maximum(np.abs(p[:, 0]) / ax, np.abs(p[:, 1]) / ay), 1.0)  # on the rectangle at its height
    assert np.allclose(p[:, 2], h)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.allclose(np.einsum("ij,ij->i", n, t_phi), 0, atol=1e-12) and np.allclose(
        np.einsum("ij,ij->i", n, t_h), 0, atol=1e-12
    )
    # the face normal: along +-x on an x face (tilted by the taper), +-y on a y face
    on_x = np.abs(np.abs(p[:, 0]) - ax) < 1e-12
    expect = np.where(
        on_x[:, None],
        np.stack([np.sign(p[:, 0]), 0 * h, -dax], 1),  # gradient of |x| - ax(h)
        np.stack([0 * h, np.sign(p[:, 1]), -day], 1),
    )
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    assert np.allclose(n, expect)
    assert np.allclose(np.linalg.norm(t_phi, axis=1), shape.perimeter(h) / (2 * np.pi))


@pytest.mark.parametrize("shape", BOXES)
def test_box_tangents_are_the_derivatives(shape):
    h, phi = _away_from_corners(shape, 300, 1)
    _, _, t_phi, t_h = shape.surface(h, phi)
    e = 1e-6
    fd_phi = (shape.surface(h, phi + e)[0] - shape.surface(h, phi - e)[0]) / (2 * e)
    fd_h = (shape.surface(h + e, phi)[0] - shape.surface(h - e, phi)[0]) / (2 * e)
    assert np.abs(fd_phi - t_phi).max() < 1e-7 and np.abs(fd_h - t_h).max() < 1e-7


def test_box_phi_is_linear_in_perimeter_length():
    shape = BOXES[0]
    corners = shape.corner_phi(0.1)
    assert np.allclose(np.degrees(corners), [36, 144, 216, 324])  # 0.3 x 0.2: corners at 0.1, 0.4, 0.6, 0.9 m of 1 m
    assert np.allclose(
        shape.surface(np.full(4, 0.1), corners)[0][:, :2], [[0.15, 0.1], [-0.15, 0.1], [-0.15, -0.1], [0.15, -0.1]]
    )
    assert np.allclose(shape.surface(0.0, 0.0)[0], [0.15, 0.0, 0.0])  # phi = 0 at the +x face's centre
    phi = np.linspace(0, 2 * np.pi, 401)  # every 2.5 mm of the 1 m perimeter; the corners are samples
    p = shape.surface(np.zeros_like(phi), phi)[0]
    assert np.allclose(np.linalg.norm(np.diff(p, axis=0), axis=1), 1.0 / 400)
    assert np.allclose(p[0], p[-1])  # the seam closes
    assert np.allclose(shape.crease_distance(0.0, np.radians([0, 36, 90, 153])), [0.1, 0.0, 0.15, 0.025])


def test_box_needs_two_knots_and_scales():
    with pytest.raises(SuitTrackError, match="exactly 2 knots"):
        BoxShape([[0, 0.1, 0.1], [0.2, 0.1, 0.1], [0.3, 0.1, 0.1]])
    with pytest.raises(SuitTrackError, match="shape.profile"):
        BoxShape([[0, 0.1, -0.1], [0.2, 0.1, 0.1]])
    s = BOXES[0].scaled(1.1, 2.0)
    assert isinstance(s, BoxShape) and np.allclose(s.profile, [[-0.5, 0.165, 0.11], [0.5, 0.165, 0.11]])
    assert BOXES[0].kind == "box" and CylinderShape([[0, 1, 1], [1, 1, 1]]).kind == "cylinder"
    assert np.isinf(CylinderShape([[0, 1, 1], [1, 1, 1]]).crease_distance(0.5, 1.0))
    assert shape_from_dict(BOXES[1].to_dict()).profile.tolist() == BOXES[1].profile.tolist()
    with pytest.raises(SuitTrackError, match=r"seg.shape.type: expected one of 'cylinder', 'box', got 'sphere'"):
        shape_from_dict({"type": "sphere", "profile": []}, "seg.shape")


def test_box_grid_curves_and_crosses():
    shape = BOXES[0]
    meridians = np.radians(9.0) + np.arange(20) * 2 * np.pi / 20
    suit = Suit([SuitSegment("box", shape, SegmentGrid(np.linspace(-0.225, 0.225, 10), meridians, 0.012))])
    c = suit.crosses()
    assert len(c["local"]) == 200
    # meridians every 5 cm along the perimeter, 2.5 cm from every corner
    ring0 = c["local"][c["ring"] == 0]
    d = np.linalg.norm(np.diff(np.concatenate([ring0, ring0[:1]]), axis=0), axis=1)
    straight = d > 0.049
    assert np.allclose(d[straight], 0.05) and (~straight).sum() == 4  # the four cuts across a corner
    assert np.allclose(shape.crease_distance(0.0, meridians).min(), 0.025)
    cv = suit.curves(0.004)
    assert np.allclose(np.einsum("ij,ij->i", cv["tangent"], cv["normal"]), 0.0, atol=1e-9)
    rings = cv["kind"] == 0
    assert np.allclose(cv["local"][rings, 2], suit.segments[0].grid.rings[cv["line"][rings]])


def test_box_body_json_round_trip(tmp_path):
    from suittrack.body.build import build_body

    model = build_body({"type": "rigid_box"})
    save_body(model, tmp_path / "body.json")
    doc = json.loads((tmp_path / "body.json").read_text())
    assert doc["segments"][0]["shape"] == {"type": "box", "profile": [[-0.25, 0.15, 0.1], [0.25, 0.15, 0.1]]}
    back = load_body(tmp_path / "body.json")
    assert isinstance(back.suit.segments[0].shape, BoxShape) and back.to_dict() == model.to_dict()
    for a, b in zip(back.suit.crosses().values(), model.suit.crosses().values()):
        assert np.array_equal(a, b)
    doc["segments"][0]["shape"]["profile"].append([0.3, 0.1, 0.1])
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(SuitTrackError) as err:
        load_body(tmp_path / "bad.json")
    assert "bad.json: segments[0].shape: shape.profile: a box has exactly 2 knots" in str(err.value)
