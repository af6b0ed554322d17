"""The ``suittrack-run`` console script: checks the ``synth`` extra (the generator renders every experiment's data)
before importing :mod:`experiments.run`, so a tracking-only install gets one ``error:`` line naming
``pip install 'suittrack[synth]'``."""

from __future__ import annotations

from collections.abc import Callable

from suittrack.extras import console_main

__all__ = ["main"]


def _run() -> Callable[[], None]:
    from experiments.run import main as run_main

    return run_main


def main() -> None:
    """``suittrack-run``: :func:`experiments.run.main` once the ``synth`` extra is found."""
    console_main("synth", "suittrack-run", _run)
