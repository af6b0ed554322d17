"""Command-line values checked before any work, each error naming the key and what was expected.

Two checks run in the apps' task wrapper (:mod:`suittrack.hydra_app`), after Hydra's composition:

* :func:`check_overrides` compares every ``key=value`` of the command line with the key's default (the config
  composed with the same group choices): a number where the default is a number (an integer where it is an
  integer, except :data:`FLOAT_OK`), ``true``/``false`` where it is a boolean, finite numbers only; and it refuses
  ``+key=value`` appends, which Hydra would accept silently (a typo then lands in ``meta.json`` unused), except
  below a free-form options table whose default is ``{}`` (``+auto.yaw_steps=16``).
* :func:`check_values` applies the ranges of :data:`RULES` to the composed config, wherever the value came from
  (a default, an ``experiment=`` file or the command line).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from suittrack.errors import SuitTrackError

__all__ = ["MAX_IMAGE_SIDE", "FLOAT_OK", "RULES", "check_overrides", "check_values"]

MAX_IMAGE_SIDE = 16384
"""The largest image side accepted at config time: Mesa's ``GL_MAX_RENDERBUFFER_SIZE`` and ``GL_MAX_VIEWPORT_DIMS``
(the renderer checks its own context's limit again when it starts)."""

FLOAT_OK = {"fps"}
"""Keys whose default is written as an integer but that take any number."""

_MISSING = object()


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _integer(lo: int, hi: int | None = None) -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        if not isinstance(value, int) or isinstance(value, bool) or value < lo or (hi is not None and value > hi):
            return f"expected an integer >= {lo}" + (f" and <= {hi}" if hi is not None else "")
        return None

    return check


def _number(
    gt: float | None = None, lt: float | None = None, ge: float | None = None, nullable: bool = False
) -> Callable[[Any], str | None]:
    words = [
        w
        for w in (gt is not None and f"> {gt:g}", ge is not None and f">= {ge:g}", lt is not None and f"< {lt:g}")
        if w
    ]
    expected = (
        "expected a finite number" + (f" {' and '.join(words)}" if words else "") + (" or null" if nullable else "")
    )

    def check(value: Any) -> str | None:
        if value is None and nullable:
            return None
        if not _is_number(value) or not math.isfinite(value):
            return expected
        if (
            (gt is not None and not value > gt)
            or (ge is not None and not value >= ge)
            or (lt is not None and not value < lt)
        ):
            return expected
        return None

    return check


def _image_size(value: Any) -> str | None:
    if value is None:
        return None
    ok = (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_IMAGE_SIDE for v in value)
    )
    return None if ok else f"expected [width, height], integers from 1 to {MAX_IMAGE_SIDE} (the OpenGL limit)"


RULES: dict[str, tuple[frozenset[str], Callable[[Any], str | None]]] = {
    "seed": (frozenset({"synth", "run"}), _integer(0, 2**32 - 1)),
    "fps": (frozenset({"synth", "run"}), _number(gt=0)),
    "frames": (frozenset({"synth", "run"}), _integer(1)),
    "max_recoveries": (frozenset({"track"}), _integer(0)),
    "video_crf": (frozenset({"synth"}), _integer(0, 51)),
    "sync.max_offset": (frozenset({"track"}), _integer(0)),
    "sync.max_frames": (frozenset({"track"}), _integer(10)),
    "rig.n": (frozenset({"synth", "run"}), _integer(1)),
    "rig.radius": (frozenset({"synth", "run"}), _number(gt=0)),
    "rig.hfov_deg": (frozenset({"synth", "run"}), _number(gt=0, lt=180)),
    "rig.fx": (frozenset({"synth", "run"}), _number(gt=0, nullable=True)),
    "rig.fy": (frozenset({"synth", "run"}), _number(gt=0, nullable=True)),
    "rig.image_size": (frozenset({"synth", "run"}), _image_size),
    "render.texel_mm": (frozenset({"synth", "run"}), _number(gt=0)),
    "tracker.search.range": (frozenset({"track", "run"}), _integer(1)),
    "tracker.edges.orientations": (frozenset({"track", "run"}), _integer(1)),
    "tracker.solve.rounds": (frozenset({"track", "run"}), _integer(1)),
    "tracker.solve.gn_iters": (frozenset({"track", "run"}), _integer(1)),
}
"""``key: (the configs it applies to, check)``: a check returns ``None`` or what was expected."""

FISHEYE_RULES: dict[str, Callable[[Any], str | None]] = {"rig.hfov_deg": _number(gt=0, lt=360)}
"""The checks that replace those of :data:`RULES` for a rig with ``lens: fisheye`` (a fisheye lens may see 180
degrees and more)."""


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if isinstance(value, (DictConfig, ListConfig)) else value


def _select(cfg: DictConfig, key: str) -> Any:
    try:
        return _plain(OmegaConf.select(cfg, key, default=_MISSING, throw_on_missing=False))
    except Exception:  # an interpolation that does not resolve here (${hydra:...}): not ours to judge
        return _MISSING


def check_values(cfg: DictConfig, config_name: str) -> None:
    """Apply :data:`RULES` to a composed config.

    Raises:
        SuitTrackError: ``key=value: expected ...`` for the first value out of its range.
    """
    fisheye = _select(cfg, "rig.lens") == "fisheye"
    for key, (configs, check) in RULES.items():
        if config_name not in configs:
            continue
        check = FISHEYE_RULES.get(key, check) if fisheye else check
        value = _select(cfg, key)
        if value is _MISSING:
            continue
        why = check(value)
        if why:
            raise SuitTrackError(f"{key}={_show(value)}: {why}")


def _show(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def _type_error(key: str, default: Any, value: Any) -> str | None:
    """What ``value`` should have been, given the key's ``default``; ``None`` if it fits."""
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "expected true or false"
    if _is_number(value) and not math.isfinite(value):
        return "expected a finite number"
    if isinstance(default, int) and key.rsplit(".", 1)[-1] not in FLOAT_OK:
        return None if isinstance(value, int) and not isinstance(value, bool) else "expected an integer"
    if _is_number(default):
        return None if _is_number(value) else "expected a number"
    return None


def _addable(defaults: DictConfig, key: str) -> bool:
    """Whether ``+key=...`` adds to a free-form options table (a default of ``{}``)."""
    parent = key.rsplit(".", 1)[0] if "." in key else None
    if parent is None:
        return False
    node = OmegaConf.select(defaults, parent, default=None, throw_on_missing=False)
    return isinstance(node, DictConfig) and len(node) == 0


def check_overrides(overrides: list[str], defaults: DictConfig, choices: Mapping[str, Any], command: str) -> None:
    """Check the command line's ``key=value`` overrides against the defaults (module docstring).

    Args:
        overrides: the job's overrides as Hydra records them (``hydra.overrides.task``).
        defaults: the config composed with the same group choices and no other override.
        choices: the config-group choices (``hydra.runtime.choices``): their overrides are Hydra's to check.
        command: the app's name, for the messages (``suittrack-synth``).

    Raises:
        SuitTrackError: naming the override and what was expected.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from suittrack.track.config import former_option

    for override in OverridesParser.create().parse_overrides(overrides):
        key = override.key_or_group
        if key.startswith("hydra") or key in choices or override.is_delete():
            continue
        if override.is_add() or override.is_force_add():
            if (override.is_add() or _select(defaults, key) is _MISSING) and not _addable(defaults, key):
                if former_option(key):
                    raise SuitTrackError(former_option(key))
                raise SuitTrackError(
                    f"{override.input_line}: {key} is not an option of {command}; options cannot be "
                    f"added with + (check the spelling; {command} --cfg job lists every option)"
                )
            continue
        default = _select(defaults, key)
        if default is _MISSING:
            continue
        if isinstance(default, dict) and former_option(key):  # tracker.outlines=true: a section now
            raise SuitTrackError(former_option(key))
        why = _type_error(key, default, _plain(override.value()))
        if why:
            raise SuitTrackError(f"{override.input_line}: {why} (the default is {_show(default)})")
