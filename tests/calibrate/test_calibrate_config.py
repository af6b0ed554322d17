"""One source of defaults: configs/calibrate.yaml equals CalibrateConfig's stage defaults, key for key."""

import pytest
import yaml

from suittrack.calibrate.bundle import BundleConfig
from suittrack.calibrate.config import CalibrateConfig
from suittrack.calibrate.intrinsics import IntrinsicsConfig
from suittrack.calibrate.origin import OriginConfig
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR


def test_yaml_equals_dataclass_defaults():
    doc = yaml.safe_load((CONFIG_DIR / "calibrate.yaml").read_text())
    assert doc["intrinsics"] == vars(IntrinsicsConfig())
    assert doc["bundle"] == vars(BundleConfig())
    assert doc["origin"] == vars(OriginConfig())
    top = CalibrateConfig()
    for key in ("cameras", "frames", "stride", "min_corners"):
        assert doc[key] == getattr(top, key), key
    assert doc["defaults"][0] == {"board": "charuco"}


@pytest.mark.parametrize(
    "cfg, key",
    [
        ({"stride": 0}, "stride"),
        ({"frames": [5, 2]}, "frames"),
        ({"bundle": {"loss": "l3"}}, "bundle.loss"),
        ({"bundle": {"solver": "ceres"}}, "bundle.solver"),
        ({"origin": {"offset": [1, 2]}}, "origin.offset"),
        ({"intrinsics": {"grid": [0, 3]}}, "intrinsics.grid"),
        ({"cameras": ["a", "a"]}, "cameras"),
        ({"nope": 1}, "unknown option"),
    ],
)
def test_bad_values_name_the_key(cfg, key):
    with pytest.raises(SuitTrackError, match=key):
        CalibrateConfig.from_dict(cfg)
