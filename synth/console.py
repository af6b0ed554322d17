"""The ``suittrack-synth`` console script: checks the ``synth`` extra (trimesh, pyrender, PyOpenGL) before importing
the generator, so a tracking-only install gets one ``error:`` line naming ``pip install 'suittrack[synth]'``."""

from __future__ import annotations

from collections.abc import Callable

from suittrack.extras import console_main

__all__ = ["main"]


def _generator() -> Callable[[], None]:
    from synth.generate import main as generate_main

    return generate_main


def main() -> None:
    """``suittrack-synth``: :func:`synth.generate.main` once the ``synth`` extra is found."""
    console_main("synth", "suittrack-synth", _generator)
