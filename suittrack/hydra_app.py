"""Shared plumbing of the Hydra command-line apps (``suittrack-synth``, ``suittrack-track``, ...).

* Config-group choices on the command line (``motion=walk``) are checked against ``suittrack/configs/<group>/`` before
  Hydra composes anything, so a typo gives one line naming the choices instead of Hydra's multi-line report.
* Hydra's own errors (an unknown key, a parse error) become one ``error: ...`` line and exit status 2.
* Before the task: the values of the command line and the composed config are checked
  (:mod:`suittrack.config_check`), naming the key.
* :class:`~suittrack.errors.SuitTrackError`, OmegaConf errors and every ``OSError`` raised by the task become one
  ``error: ...`` line on stderr and exit status 1, without a traceback; SIGINT and SIGTERM one line and 130 / 143
  (:mod:`suittrack.interrupt`).
"""

from __future__ import annotations

import functools
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from suittrack.errors import SuitTrackError

__all__ = ["CONFIG_DIR", "SELF_CHECKED", "HydraEntry", "hydra_entry", "fail", "task_checks"]

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
_GROUP_ARG = re.compile(r"^\+?([A-Za-z_][\w]*)=(.*)$")
SELF_CHECKED = frozenset({"run"})
"""Apps whose task runs :func:`task_checks` itself: ``suittrack-run`` records every failure of a run, a bad value
included, in its ``experiment.json`` (and a sweep goes on with the next run)."""
_UNKNOWN_KEY = re.compile(r"^Could not override '([^']+)'")
_APPEND_EXISTING = re.compile(r"An item is already at '([^']+)'")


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


def _hydra_error_line(exc: BaseException, command: str) -> str:
    """One line for an error of Hydra's own (an unknown key, a parse error, a missing config, a bad append)."""
    from suittrack.track.config import former_option  # the tracker's renamed options (imports torch: here only)

    text = str(exc)
    unknown = _UNKNOWN_KEY.match(text)
    former = former_option(unknown.group(1)) if unknown else None
    if former:
        return former
    if unknown:
        return (
            f"{unknown.group(1)}: unknown option of {command} "
            f"(check the spelling; {command} --cfg job lists every option)"
        )
    append = _APPEND_EXISTING.search(text)
    if append:
        return f"+{append.group(1)}=...: {append.group(1)} is already an option; set it without the +"
    override = getattr(exc, "override", None)
    if override is not None:
        first = text.splitlines()[0] if text else type(exc).__name__
        if first.startswith("LexerNoViableAltException"):
            return (
                f"{override}: cannot parse (a space, bracket or non-ASCII letter); quote the value: "
                f"'{_quoted(str(override))}'"
            )
        return f"{override}: cannot parse ({first}; see https://hydra.cc/docs/advanced/override_grammar/basic)"
    text = text.split("Config search path:")[0]
    parts: list[str] = []
    for line in text.splitlines():
        if line.strip():
            parts.append(("" if not parts or not line.startswith("\t") else ",") + " " + line.strip())
    return "".join(parts).strip().replace(":,", ":") or type(exc).__name__


def _quoted(override: str) -> str:
    key, sep, value = override.partition("=")
    return f'{key}="{value}"' if sep else override


def task_checks(cfg: Any, config_name: str) -> None:
    """The checks of :mod:`suittrack.config_check` on the job's config, with Hydra's record of its overrides.

    The wrapper of :func:`hydra_entry` runs them before the task, except for the configs of :data:`SELF_CHECKED`,
    whose task calls this itself where it records its failures.

    Raises:
        SuitTrackError: naming the key and what was expected.
    """
    from hydra import compose
    from hydra.core.hydra_config import HydraConfig

    from suittrack.config_check import check_overrides, check_values

    command = f"suittrack-{config_name}"
    if HydraConfig.initialized():
        hc = HydraConfig.get()
        overrides = list(hc.overrides.task)
        choices = {k: v for k, v in hc.runtime.choices.items() if not k.startswith("hydra")}
        if any(not o.startswith(("hydra", "~")) for o in overrides):
            groups = [
                f"{k}={v}" if v is not None else f"{k}=null"
                for k, v in choices.items()
                if any(o.lstrip("+").startswith(f"{k}=") for o in overrides)
            ]
            check_overrides(overrides, compose(config_name, overrides=groups), choices, command)
    check_values(cfg, config_name)


@dataclass(frozen=True)
class HydraEntry:
    """A console-script entry point made by :func:`hydra_entry`: calling it runs the app under Hydra.

    Attributes:
        main: the entry point (parses the command line, runs the task, turns failures into one line).
        task: the undecorated task ``task(cfg)``, for tests that compose a config themselves.
    """

    main: Callable[[], None]
    task: Callable[[Any], Any]

    def __call__(self) -> None:
        """Run the app on ``sys.argv``."""
        self.main()


def hydra_entry(config_name: str) -> Callable[[Callable[[Any], Any]], HydraEntry]:
    """Decorate a task ``fn(cfg)`` into a console-script entry point running it under Hydra.

    Every failure the user can cause ends in one ``error: ...`` line and a non-zero exit status, without a
    traceback: Hydra's own errors (unknown keys, parse errors; exit 2), values of the wrong type or range
    (:mod:`suittrack.config_check`), :class:`SuitTrackError`, OmegaConf errors, any ``OSError`` (no space left,
    read-only file system, permission denied, ...: the path and the reason), and SIGINT / SIGTERM (exit 130 / 143,
    :mod:`suittrack.interrupt`).
    """

    def wrap(fn: Callable[[Any], Any]) -> HydraEntry:
        import hydra

        task = _checked_task(fn, config_name)
        hydra_main = hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name=config_name)(task)
        return HydraEntry(_entry_main(hydra_main, f"suittrack-{config_name}"), fn)

    return wrap


def _checked_task(fn: Callable[[Any], Any], config_name: str) -> Callable[[Any], Any]:
    """``fn(cfg)`` with the config's checks first (unless it checks itself) and every user error as one line."""
    from omegaconf.errors import OmegaConfBaseException

    from suittrack.files import os_error_line
    from suittrack.interrupt import MESSAGE, exit_code, install_done, install_startup, install_unwinding

    @functools.wraps(fn)
    def task(cfg: Any) -> Any:
        install_unwinding()
        try:
            if config_name not in SELF_CHECKED:
                task_checks(cfg, config_name)
            result = fn(cfg)
        except SuitTrackError as exc:
            fail(str(exc))
        except OmegaConfBaseException as exc:
            fail(str(exc).splitlines()[0])
        except OSError as exc:
            fail(os_error_line(exc.filename, exc) if exc.filename else (exc.strerror or str(exc) or type(exc).__name__))
        except KeyboardInterrupt as exc:
            fail(MESSAGE, code=exit_code(exc))
        finally:
            install_startup()
        install_done()
        return result

    return task


def _entry_main(hydra_main: Callable[[], Any], command: str) -> Callable[[], None]:
    """The console script: runs ``hydra_main`` with Hydra's errors as one line naming ``command`` (exit 2)."""
    from hydra.errors import HydraException

    from suittrack.interrupt import MESSAGE, exit_code, install_startup

    def main() -> None:
        install_startup()
        _check_group_choices(sys.argv[1:])
        full = os.environ.get("HYDRA_FULL_ERROR")
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises its errors instead of printing its report
        try:
            hydra_main()
        except HydraException as exc:
            if full == "1":
                raise
            fail(_hydra_error_line(exc, command), code=2)
        except KeyboardInterrupt as exc:
            fail(MESSAGE, code=exit_code(exc))
        finally:
            if full is None:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            else:
                os.environ["HYDRA_FULL_ERROR"] = full

    return main
