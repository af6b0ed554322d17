"""One source of defaults: every shipped Hydra yaml equals the defaults of the Python it configures.

The groups with a dataclass of their own are tested beside it (``tracker/default.yaml`` in
``tests/track/test_config.py``, ``calibrate.yaml`` in ``tests/calibrate/test_calibrate_config.py``,
``board/charuco.yaml`` in ``tests/calibrate/test_board.py``, ``render/*.yaml`` in ``tests/synth``, ``track.yaml``'s
``sync`` in ``tests/io/test_sync.py``). Here: the ``acquire`` group (a value it states must be the dataclass's: the
yaml documents the defaults, it never overrides them) and every app's own keys against its dataclass or the
library function it calls. :data:`COVERED` lists each shipped yaml and where it is tested, so a new one fails here
until it is placed."""

from __future__ import annotations

import inspect
from dataclasses import asdict, fields
from typing import Any

import yaml

from suittrack.acquire.config import AcquireConfig
from suittrack.apps.acquire import AcquireApp
from suittrack.apps.track import TrackApp
from suittrack.hydra_app import CONFIG_DIR
from suittrack.initialize import InitConfig
from suittrack.io.export import export
from suittrack.io.postprocess import PostprocessConfig
from suittrack.io.viewer import log_run, view_run

COVERED = {
    "acquire.yaml": "here",
    "acquire/default.yaml": "here",
    "board/charuco.yaml": "tests/calibrate/test_board.py",
    "calibrate.yaml": "tests/calibrate/test_calibrate_config.py",
    "export.yaml": "here",
    "render/flat.yaml": "tests/synth/test_render_config.py",
    "render/lit.yaml": "tests/synth/test_render_config.py",
    "track.yaml": "here (sync: tests/io/test_sync.py)",
    "tracker/default.yaml": "tests/track/test_config.py",
    "view.yaml": "here",
}
"""The yaml files whose keys are a dataclass's or a function's defaults, and where each is tested. The others
(``run.yaml``, ``synth.yaml``, experiments, sweeps, rigs, motions, bodies, occluders, the checkerboard) configure
the generator and the experiments, or are presets that differ from the defaults on purpose."""

PRESETS = ("board/checkerboard.yaml", "body/", "experiment/", "hydra/", "motion/", "occluders/", "rig/", "sweep/")


def _load(name: str) -> dict[str, Any]:
    return yaml.safe_load((CONFIG_DIR / name).read_text())


def _listed(value: Any) -> Any:
    """Tuples as lists, nested, so a dataclass's ``asdict`` compares with yaml."""
    if isinstance(value, dict):
        return {k: _listed(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_listed(v) for v in value]
    return value


def _stated_differences(doc: dict[str, Any], ref: dict[str, Any], prefix: str = "") -> list[str]:
    """``key: yaml value != default`` for every value ``doc`` states that differs from ``ref`` (nested)."""
    out = []
    for key, value in doc.items():
        if key not in ref:
            out.append(f"{prefix}{key}: not an option")
        elif isinstance(value, dict) and isinstance(ref[key], dict):
            out += _stated_differences(value, ref[key], f"{prefix}{key}.")
        elif _listed(value) != _listed(ref[key]):
            out.append(f"{prefix}{key}: {value!r} != {ref[key]!r}")
    return out


def _app_keys(name: str) -> dict[str, Any]:
    """An app yaml's own keys: without Hydra's ``defaults``/``hydra`` and the required ``???`` ones."""
    doc = _load(name)
    return {k: v for k, v in doc.items() if k not in ("defaults", "hydra") and v != "???"}


def _signature_defaults(fn: Any) -> dict[str, Any]:
    return {p.name: p.default for p in inspect.signature(fn).parameters.values() if p.default is not p.empty}


def test_every_shipped_default_yaml_is_covered():
    shipped = sorted(p.relative_to(CONFIG_DIR).as_posix() for p in CONFIG_DIR.rglob("*.yaml"))
    generator = {"run.yaml", "synth.yaml"}
    unplaced = [n for n in shipped if n not in COVERED and n not in generator and not n.startswith(PRESETS)]
    assert unplaced == []
    assert all((CONFIG_DIR / n).is_file() for n in COVERED)


def test_acquire_group_states_only_the_dataclass_defaults():
    doc = _load("acquire/default.yaml")
    assert _stated_differences(doc, asdict(AcquireConfig())) == []
    assert AcquireConfig.from_dict(doc) == AcquireConfig()


def test_acquire_app_keys_are_its_dataclass_defaults():
    doc = _app_keys("acquire.yaml")
    defaults = {f.name: f.default for f in fields(AcquireApp) if f.name not in ("data", "out", "acquire")}
    assert doc == defaults


def test_track_app_keys_are_its_dataclass_defaults():
    doc = _app_keys("track.yaml")
    assert InitConfig.from_dict(doc.pop("auto")) == InitConfig()
    doc.pop("sync")  # tests/io/test_sync.py
    skip = ("data", "out", "tracker", "auto", "sync")
    assert doc == {f.name: f.default for f in fields(TrackApp) if f.name not in skip}


def test_export_app_keys_are_the_library_defaults():
    doc = _app_keys("export.yaml")
    post = {k: doc.pop(k) for k in ("fill_gaps_max_frames", "fill_method", "filter")}
    assert post == _listed(asdict(PostprocessConfig()))
    assert PostprocessConfig.from_dict(post) == PostprocessConfig()
    defaults = _signature_defaults(export)
    assert doc.pop("format") == "bvh"  # the app's own choice: export() takes the formats as an argument
    assert doc.pop("bvh_units") == defaults["units"]
    assert doc == {k: defaults[k] for k in doc}


def test_view_app_keys_are_the_library_defaults():
    doc = _app_keys("view.yaml")
    defaults = {**_signature_defaults(log_run), **_signature_defaults(view_run)}  # view_run passes **options on
    doc["data_dir"] = doc.pop("data")
    assert doc.pop("progress") is True and defaults["progress"] is False  # apps show progress, the library does not
    assert doc == {k: defaults[k] for k in doc}
