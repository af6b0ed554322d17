"""One source of defaults: the shipped tracker yaml equals TrackerConfig's nested defaults, section for section; the
nested mapping's errors name the key and its section's keys, and the former flat options name their new place."""

from dataclasses import fields

import pytest
import yaml
from hydra import compose, initialize_config_dir

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR
from suittrack.track.config import (
    RENAMED,
    SECTIONS,
    CoarseConfig,
    SearchConfig,
    TrackerConfig,
    former_option,
)


def test_yaml_equals_dataclass_defaults():
    doc = yaml.safe_load((CONFIG_DIR / "tracker" / "default.yaml").read_text())
    assert doc == TrackerConfig().to_dict()
    assert list(doc) == [f.name for f in fields(TrackerConfig)]  # the yaml in the dataclass's order
    for name, kind in SECTIONS.items():
        assert list(doc[name]) == [f.name for f in fields(kind)], name
    assert TrackerConfig.from_dict(doc) == TrackerConfig()


def test_round_trip_and_partial_sections():
    cfg = TrackerConfig.from_dict({"search": {"range": 4, "mu": [0.4, 0.6]}, "coarse": {"enabled": False}})
    assert cfg.search == SearchConfig(range=4, mu=(0.4, 0.6)) and cfg.coarse == CoarseConfig(enabled=False)
    assert cfg.edges == TrackerConfig().edges and cfg.threads == 1  # the other sections keep their defaults
    assert TrackerConfig.from_dict(cfg.to_dict()) == cfg
    assert TrackerConfig.from_dict(None) == TrackerConfig.from_dict({}) == TrackerConfig()


def test_updated_changes_one_field_of_a_section():
    base = TrackerConfig.from_dict({"coarse": {"vertical_m": 0.06, "angle_deg": 20.0}})
    out = base.updated({"coarse": {"vertical_m": 0.03}, "threads": 2})
    assert out.coarse == CoarseConfig(vertical_m=0.03, angle_deg=20.0) and out.threads == 2
    assert base.coarse.vertical_m == 0.06  # frozen: the original is untouched
    with pytest.raises(SuitTrackError, match=r"tracker.coarse: unknown option\(s\) \['vertical'\]"):
        base.updated({"coarse": {"vertical": 0.03}})


def test_unknown_key_names_it_and_the_section_keys():
    with pytest.raises(SuitTrackError) as exc:
        TrackerConfig.from_dict({"search": {"rnage": 4}})
    assert str(exc.value) == (
        "tracker.search: unknown option(s) ['rnage']; expected some of ['choice', 'mask_threshold', 'min_threshold', "
        "'mu', 'range', 'relative_threshold']"
    )
    with pytest.raises(SuitTrackError, match=r"tracker: unknown option 'serch'; expected some of \['coarse', "):
        TrackerConfig.from_dict({"serch": {"range": 4}})


@pytest.mark.parametrize("old", sorted(RENAMED))
def test_every_former_flat_key_names_its_new_place(old):
    section, name = RENAMED[old].split(".")
    assert name in {f.name for f in fields(SECTIONS[section])}
    with pytest.raises(SuitTrackError) as exc:
        TrackerConfig.from_dict({old: True})
    assert str(exc.value).startswith(f"tracker.{old}: this option is now tracker.{section}.{name} ")
    assert former_option(f"tracker.{old}") == former_option(f"+tracker.{old}") == str(exc.value)


def test_former_option_only_for_former_tracker_keys():
    assert former_option("tracker.search.range") is None and former_option("tracker.threads") is None
    assert former_option("render.search_range") is None and former_option("search_range") is None
    nested = {f"{s}.{f.name}" for s, k in SECTIONS.items() for f in fields(k)}
    assert set(RENAMED.values()) == nested - ADDED_SINCE_NESTING  # every former flat option has its new place


ADDED_SINCE_NESTING = (
    {"coarse.translation_levels", "coarse.tilt", "sites.reselect", "search.relative_threshold", "search.min_threshold"}
    | {f"loss.{name}" for name in ("jump_ratio", "jump_floor_px", "level_rate", "min_seen_fraction")}
    | {"solve.segment_sites", "solve.hold_lost", "outlines.weight"}
    | {f"coarse.fast_{name}" for name in ("velocity_deg", "gain", "max_deg")}
    | {f"{section}.{f.name}" for section in ("crosses", "refind", "start", "refit") for f in fields(SECTIONS[section])}
)  # options that never had a flat name


def test_a_section_given_a_value_is_an_error():
    with pytest.raises(SuitTrackError, match="tracker.outlines: this option is now tracker.outlines.enabled"):
        TrackerConfig.from_dict({"outlines": True})  # the former flat switch
    with pytest.raises(SuitTrackError, match=r"tracker.loss: expected a section \(a mapping\) of \['good_fraction'"):
        TrackerConfig.from_dict({"loss": 0.4})


def test_values_validated():
    with pytest.raises(SuitTrackError, match="tracker.threads"):
        TrackerConfig.from_dict({"threads": -1})
    with pytest.raises(SuitTrackError, match="tracker.solve.prior: expected 'constant_velocity' or 'none'"):
        TrackerConfig.from_dict({"solve": {"prior": "linear"}})
    with pytest.raises(SuitTrackError, match="search.range, edges.orientations, solve.rounds and solve.gn_iters"):
        TrackerConfig.from_dict({"solve": {"gn_iters": 0}})
    with pytest.raises(SuitTrackError, match="tracker.refind: grid_deg must be > 0"):
        TrackerConfig.from_dict({"refind": {"hypotheses": 0}})
    with pytest.raises(SuitTrackError, match="tracker.start.on_loss: expected 'off', 'predicted', 'last' or 'both'"):
        TrackerConfig.from_dict({"start": {"on_loss": "wide"}})


def test_every_experiment_tracker_block_is_accepted():
    """Each ``experiment=`` file's ``tracker:`` block composes into the group and reads into a config."""
    names = sorted(p.stem for p in (CONFIG_DIR / "experiment").glob("*.yaml"))
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        for name in names:
            cfg = compose("run", overrides=[f"experiment={name}"])
            TrackerConfig.from_dict(_plain(cfg.tracker))
        rigid = compose("run", overrides=["experiment=rigid_mono"])
    out = TrackerConfig.from_dict(_plain(rigid.tracker))
    assert (out.edges.mode, out.search.choice, out.coarse.vertical_m) == ("grey", "nearest", 0.06)


def _plain(node):
    from omegaconf import OmegaConf

    return OmegaConf.to_container(node, resolve=True)
