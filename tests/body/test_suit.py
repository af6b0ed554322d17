import json

import numpy as np
import pytest
import torch

from suittrack.body.model import BodyModel, load_body, save_body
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
        phi = np.arctan2(cv["local"][mer, 1] / seg.shape.radii(cv["local"][mer, 2])[1],
                         cv["local"][mer, 0] / seg.shape.radii(cv["local"][mer, 2])[0])
        assert np.allclose(np.angle(np.exp(1j * (phi - seg.grid.meridians[cv["line"][mer]]))), 0.0, atol=1e-9)
        # meridians run from the first ring to the last
        assert np.isclose(cv["local"][mer, 2].min(), seg.grid.rings[0]) and np.isclose(cv["local"][mer, 2].max(), seg.grid.rings[-1])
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


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["segments"][1].pop("grid"), "segments[1]: missing 'grid'"),
    (lambda d: d["segments"][2]["joint"].update(axes=[[0, 0, 2]] * 3), "unit vectors"),
    (lambda d: d["segments"][0]["shape"].update(type="sphere"), "segments[0].shape.type"),
    (lambda d: d.update(format="other"), "format"),
    (lambda d: d["segments"][3].update(parent="nobody"), "parent 'nobody'"),
])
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
