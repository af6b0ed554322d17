"""Ctrl-C (SIGINT) and SIGTERM in the command-line apps: one line, exit status 130 / 143, no temporary folder left.

Two phases:

* **start-up** (imports, Hydra's composition, before the task runs): nothing has been written, so a signal prints
  ``error: interrupted; nothing was written`` and ends the process at once (:func:`install_startup`; installed by
  ``suittrack/__init__.py`` as soon as a ``suittrack-*`` console script imports the package, so even a Ctrl-C during
  the imports of torch prints no traceback);
* **work** (the task): a signal raises :class:`Interrupted` (a :class:`KeyboardInterrupt`) in the main thread, so
  that ``with`` blocks unwind and :func:`suittrack.files.atomic_folder` removes its temporary folder; the app's
  wrapper then prints the line and exits with :attr:`Interrupted.code` (:func:`install_unwinding`). The signal is
  also remembered: library code that swallows the exception (a bare ``except:``) cannot make the run carry on and
  commit, because writers call :func:`check` before they rename into place; and clean-up inside :func:`deferred`
  (removing the temporary folder) is not cut short by a second Ctrl-C;
* **done** (the task finished): a signal ends the process quietly (:func:`install_done`).

``SIGTERM`` is what ``timeout``, Slurm and ``docker stop`` send; it is treated like Ctrl-C (exit 143 = 128 + 15).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = [
    "Interrupted",
    "MESSAGE",
    "install_startup",
    "install_unwinding",
    "install_done",
    "exit_code",
    "check",
    "deferred",
]

MESSAGE = "interrupted; nothing was written"
"""The one line (after ``error: ``) of an interrupted command."""

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_IGNORED = frozenset(sig for sig in _SIGNALS if signal.getsignal(sig) == signal.SIG_IGN)
"""Signals the process was started with ignored (``nohup``, a background job of a script): they stay ignored."""


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM received while a command works; ``code`` is its exit status (128 + signal number)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.code = 128 + signum


def exit_code(exc: BaseException) -> int:
    """The exit status of an interrupted command: 143 for SIGTERM, 130 for SIGINT (a plain ``KeyboardInterrupt``)."""
    return int(getattr(exc, "code", 128 + signal.SIGINT))


def _exit_now(signum: int, frame: FrameType | None) -> None:
    os.write(2, f"error: {MESSAGE}\n".encode())
    os._exit(128 + signum)


def _exit_quietly(signum: int, frame: FrameType | None) -> None:
    os._exit(128 + signum)


_pending: int | None = None
_deferring = 0


def _raise(signum: int, frame: FrameType | None) -> None:
    global _pending
    _pending = signum
    if not _deferring:
        raise Interrupted(signum)


def check() -> None:
    """Raise :class:`Interrupted` if a signal came while the task works (an exception that library code swallowed,
    e.g. in a bare ``except:`` or a ``__del__``, or one received during :func:`deferred`). Writers call this before
    they commit (:func:`suittrack.files.atomic_folder`, before its rename) and between frames. Outside the work
    phase (no handler of :func:`install_unwinding` installed) it does nothing."""
    if _pending is not None and any(signal.getsignal(sig) is _raise for sig in _SIGNALS):
        raise Interrupted(_pending)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside: a signal is recorded, not raised (clean-up code that must finish, such as removing a temporary
    folder); :func:`check` raises it afterwards."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1


def _install(handler) -> bool:
    global _pending
    _pending = None
    if threading.current_thread() is not threading.main_thread():
        return False  # signal handlers belong to the main thread (a joblib thread runs the task: keep the defaults)
    for sig in _SIGNALS:
        if sig not in _IGNORED:
            signal.signal(sig, handler)
    return True


def install_startup() -> bool:
    """Until the task runs: a signal prints the one line and exits at once (nothing written yet). Returns whether
    the handlers were installed (only from the main thread)."""
    return _install(_exit_now)


def _unraisable(unraisable: sys.UnraisableHookArgs) -> None:
    """``sys.unraisablehook`` of the work phase: an :class:`Interrupted` raised where Python cannot propagate it (a
    weakref callback, such as the import system's module-lock clean-up, or a ``__del__``) is dropped without the
    ``Exception ignored in ...`` traceback: it is remembered, and :func:`check` raises it where the task can unwind.
    Anything else goes to the default hook."""
    if isinstance(unraisable.exc_value, Interrupted):
        return
    sys.__unraisablehook__(unraisable)


def install_unwinding() -> bool:
    """While the task runs: a signal raises :class:`Interrupted` so that clean-up code runs, and is remembered for
    :func:`check`. Returns whether the handlers were installed (only from the main thread)."""
    installed = _install(_raise)
    if installed:
        sys.unraisablehook = _unraisable
    return installed


def install_done() -> bool:
    """After the task has finished (its output in place): a signal ends the process without a message."""
    return _install(_exit_quietly)
