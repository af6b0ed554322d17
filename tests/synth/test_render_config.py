"""``render/*.yaml`` against :class:`synth.render.RenderConfig`: one source of defaults, the yaml tested against it;
bad realism options are one line naming the option."""

from dataclasses import fields

import pytest
import yaml

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR
from synth.render import RenderConfig


@pytest.mark.parametrize("name", ["flat", "lit"])
def test_yaml_equals_dataclass_defaults(name):
    doc = yaml.safe_load((CONFIG_DIR / "render" / f"{name}.yaml").read_text())
    assert list(doc) == [f.name for f in fields(RenderConfig)]  # the yaml in the dataclass's order
    defaults = {f.name: f.default for f in fields(RenderConfig)}
    differ = {k for k in doc if doc[k] != defaults[k]}
    assert differ == ({"shading"} if name == "lit" else set()), differ
    RenderConfig(**doc)  # and it is valid


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("codec", "png", "render.codec: expected one of none, jpeg, h264"),
        ("quality", 0, "render.quality: expected an integer from 1 to 100"),
        ("quality", 70.5, "render.quality"),
        ("exposure_s", -0.01, "render.exposure_s: expected a number >= 0"),
        ("subframes", 2.5, "render.subframes"),
        ("gain_spread", 1.0, "render.gain_spread: expected a number in [0, 1)"),
        ("vignetting", 1.5, "render.vignetting"),
        ("shot_sigma", -1, "render.shot_sigma"),
        ("calib_error_px", -0.5, "render.calib_error_px"),
        ("sync_jitter_ms", -2, "render.sync_jitter_ms"),
        ("cloth_slip_mm", -1, "render.cloth_slip_mm"),
        ("light_motion_deg_s", float("nan"), "render.light_motion_deg_s"),
    ],
)
def test_bad_realism_option_is_one_line(option, value, expected):
    with pytest.raises(SuitTrackError, match=expected.replace("[", r"\[").replace(")", r"\)")) as err:
        RenderConfig(**{option: value})
    assert "\n" not in str(err.value)
