"""Optional dependencies (the package's extras) and objects named in a config by their dotted path.

The tracking install (``pip install suittrack``) has no OpenGL: meshes and offscreen rendering (trimesh, pyrender,
PyOpenGL) are the ``synth`` extra, needed by the generator (``suittrack-synth``, ``suittrack-run``) and by the
acquisition's bias correction, whose renderer the apps take from the config (``acquire.debias_renderer``, a dotted
path resolved here at run time: nothing in :mod:`suittrack` imports :mod:`synth`). A feature used without its
extra raises :class:`MissingExtraError`, whose message names the ``pip install`` that brings it.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from typing import Any

from suittrack.errors import SuitTrackError

__all__ = [
    "EXTRAS",
    "MissingExtraError",
    "console_main",
    "install_hint",
    "missing_modules",
    "require_extra",
    "resolve_object",
]

EXTRAS: dict[str, tuple[str, ...]] = {
    "synth": ("trimesh", "pyrender", "OpenGL"),
    "motions": ("pybullet",),
    "viewer": ("rerun",),
}
"""``extra: the top-level modules it installs`` (``pyproject.toml`` ``[project.optional-dependencies]``)."""


class MissingExtraError(SuitTrackError):
    """A feature was used without the optional packages it needs; the message names the ``pip install``."""


def install_hint(extra: str) -> str:
    """The command that installs ``extra``: ``pip install 'suittrack[extra]'``."""
    return f"pip install 'suittrack[{extra}]'"


def missing_modules(extra: str) -> list[str]:
    """The modules of ``extra`` (a key of :data:`EXTRAS`) that cannot be found, without importing any."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; expected one of {', '.join(EXTRAS)}")
    missing = []
    for name in EXTRAS[extra]:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken or blocked package counts as missing
            found = False
        if not found:
            missing.append(name)
    return missing


def require_extra(extra: str, feature: str) -> None:
    """Raise :class:`MissingExtraError` when a module of ``extra`` is missing.

    Args:
        extra: a key of :data:`EXTRAS`, e.g. ``"synth"``.
        feature: what needs it, for the message, e.g. ``"suittrack-synth"``.
    """
    missing = missing_modules(extra)
    if missing:
        raise MissingExtraError(
            f"{feature} needs the '{extra}' extra ({', '.join(missing)} not installed): {install_hint(extra)}"
        )


def resolve_object(path: str, key: str, extra: str | None = None, hint: str = "") -> Any:
    """The object named by a dotted path ``package.module.name`` (a config's factory), imported now.

    Args:
        path: ``module.attribute``, e.g. ``"synth.render.capture_renderer"``.
        key: the config key that named it, for the message, e.g. ``"acquire.debias_renderer"``.
        extra: the extra that provides it, named in the message when its module cannot be imported.
        hint: appended to the message, e.g. how to turn the feature off.

    Raises:
        MissingExtraError: the module (or one it imports) is not installed.
        SuitTrackError: ``path`` is not a dotted path, or the module has no such attribute.
    """
    module_name, _, attr = str(path).rpartition(".")
    suffix = f"; {hint}" if hint else ""
    if not module_name or not attr:
        raise SuitTrackError(f"{key}={path}: expected a dotted path module.name{suffix}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        need = f": {install_hint(extra)}" if extra else ""
        raise MissingExtraError(f"{key}={path}: cannot import {module_name} ({exc}){need}{suffix}") from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise SuitTrackError(f"{key}={path}: module {module_name} has no {attr}{suffix}") from None


def console_main(extra: str, command: str, load: Callable[[], Callable[[], None]]) -> None:
    """Run a console script that needs ``extra``: one ``error:`` line and exit status 1 when it is missing.

    Args:
        extra: a key of :data:`EXTRAS`.
        command: the script's name, e.g. ``"suittrack-synth"``.
        load: imports the script's real entry point and returns it (called only once the extra is there).
    """
    from suittrack.hydra_app import fail

    try:
        require_extra(extra, command)
    except MissingExtraError as exc:
        fail(str(exc))
    load()()
