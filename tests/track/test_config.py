"""One source of defaults: the shipped tracker yaml equals TrackerConfig's defaults, key for key."""

from dataclasses import fields

import pytest
import yaml

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR
from suittrack.track.config import TrackerConfig


def test_yaml_equals_dataclass_defaults():
    doc = yaml.safe_load((CONFIG_DIR / "tracker" / "default.yaml").read_text())
    defaults = {f.name: getattr(TrackerConfig(), f.name) for f in fields(TrackerConfig)}
    defaults["mu"] = list(defaults["mu"])
    assert doc == defaults


def test_threads_validated():
    with pytest.raises(SuitTrackError, match="tracker.threads"):
        TrackerConfig.from_dict({"threads": -1})
