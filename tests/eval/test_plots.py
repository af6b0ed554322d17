import cv2
import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.eval.metrics import evaluate
from suittrack.eval.plots import plot_angle_errors, plot_error_per_frame, plot_error_per_joint


@pytest.fixture(scope="module")
def metrics(suit_model):
    g = torch.Generator().manual_seed(3)
    gt = torch.zeros(12, suit_model.num_dofs, dtype=torch.float64)
    gt[:, 2] = 1.0
    gt[:, 6:] = 0.3 * torch.rand(12, suit_model.num_dofs - 6, generator=g, dtype=torch.float64)
    pred = gt + 0.02 * torch.randn(gt.shape, generator=g, dtype=torch.float64)
    status = np.zeros(12, int)
    status[[4, 5, 9]] = 1
    return evaluate(pred, gt, suit_model, status=status)


def _check_png(path):
    assert path.is_file() and path.stat().st_size > 1000
    img = cv2.imread(str(path))
    assert img is not None and img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 1.0  # something is drawn
    assert not list(path.parent.glob(".*tmp*"))  # no temporary left behind


def test_plot_error_per_frame(metrics, tmp_path):
    out = plot_error_per_frame(metrics, tmp_path / "per_frame.png", title="walk")
    assert out == tmp_path / "per_frame.png"
    _check_png(out)
    # lost frames given as indices only, and no lost frames at all
    only_idx = {k: v for k, v in metrics.items() if k != "status"}
    _check_png(plot_error_per_frame(only_idx, tmp_path / "idx.png"))
    _check_png(plot_error_per_frame({"mpjpe_per_frame_mm": [3.0, 4.0, 2.0]}, tmp_path / "bare.png"))


def test_plot_error_per_joint(metrics, tmp_path):
    _check_png(plot_error_per_joint(metrics, tmp_path / "sub" / "per_joint.png"))


def test_plot_angle_errors(metrics, tmp_path):
    _check_png(plot_angle_errors(metrics, tmp_path / "angles.png"))
    _check_png(plot_angle_errors({"angle_rmse_per_dof_deg": {}}, tmp_path / "empty.png"))  # a rigid body


def test_missing_key_raises(tmp_path):
    with pytest.raises(SuitTrackError, match="mpjpe_per_joint_mm"):
        plot_error_per_joint({}, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
