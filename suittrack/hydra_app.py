"""Shared plumbing of the Hydra command-line apps (``suittrack-synth``, ``suittrack-track``, ...).

* Config-group choices on the command line (``motion=walk``) are checked against ``configs/<group>/`` before
  Hydra composes anything, so a typo gives one line naming the choices instead of Hydra's multi-line report.
* :class:`~suittrack.errors.SuitTrackError` and OmegaConf errors raised by the task become one
  ``error: ...`` line on stderr and exit status 1, without a traceback.
"""

from __future__ import annotations

import functools
import re
import sys
from pathlib import Path
from typing import Any, Callable

from suittrack.errors import SuitTrackError

__all__ = ["CONFIG_DIR", "hydra_entry", "fail"]

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
_GROUP_ARG = re.compile(r"^\+?([A-Za-z_][\w]*)=(.*)$")


def fail(message: str, code: int = 1) -> None:
    """Print ``error: message`` on one line to stderr and exit with ``code``."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    sys.exit(code)


def _check_group_choices(argv: list[str]) -> None:
    for arg in argv:
        m = _GROUP_ARG.match(arg)
        if not m:
            continue
        group, value = m.groups()
        folder = CONFIG_DIR / group
        if not folder.is_dir():
            continue
        choices = sorted(p.stem for p in folder.glob("*.yaml") if not p.stem.startswith("_"))  # _name: shared parts
        for choice in value.split(","):
            if choice and not (folder / f"{choice}.yaml").is_file():
                fail(f"{group}={choice}: unknown {group}; choose one of {', '.join(choices)}", code=2)


def hydra_entry(config_name: str) -> Callable[[Callable[[Any], Any]], Callable[[], None]]:
    """Decorate a task ``fn(cfg)`` into a console-script entry point running it under Hydra."""

    def wrap(fn: Callable[[Any], Any]) -> Callable[[], None]:
        import hydra
        from omegaconf.errors import OmegaConfBaseException

        @functools.wraps(fn)
        def task(cfg: Any) -> Any:
            try:
                return fn(cfg)
            except SuitTrackError as exc:
                fail(str(exc))
            except OmegaConfBaseException as exc:
                fail(str(exc).splitlines()[0])
            except KeyboardInterrupt:
                fail("interrupted; nothing was written", code=130)

        hydra_main = hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name=config_name)(task)

        def main() -> None:
            _check_group_choices(sys.argv[1:])
            hydra_main()

        main.task = fn  # type: ignore[attr-defined]
        return main

    return wrap
