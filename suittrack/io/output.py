"""Output folders that never cost a user their data: checked before any work, written aside, renamed when complete.

Every command that writes a folder (``suittrack-synth``, ``suittrack-track``, ``suittrack-run``) goes through
:func:`check_output_folder` before it starts and :func:`write_folder` to write:

* ``out`` must not be a file, nor sit under a file, nor be the input, inside the input, or above it (a folder
  that contains the input): replacing it would delete the input.
* An existing ``out`` is replaced only with ``overwrite=true`` and only when it is a finished output of the
  same command (its marker file :data:`MARKER`, written last, names the command), or an empty folder.
  Anything else is refused with one line; nothing is deleted.
* The folder is written to a hidden sibling ``.<name>.tmp-<pid>-<random>``, the marker last, then renamed into place;
  the checks are repeated just before the rename, and ``os.rename`` onto a non-empty folder fails, so a
  concurrent writer loses cleanly instead of silently replacing the other's output.
* Hidden siblings ``.<name>.tmp-<pid>-*`` (and ``.<name>.old-<pid>-*``) left by a run that was killed (its process
  ``pid`` no longer runs on this machine) are removed, with a warning, before a new run writes ``out``
  (:func:`suittrack.files.remove_stale_temporaries`).

The writing aside and renaming is :mod:`suittrack.files` (:func:`~suittrack.files.atomic_folder`, and
:func:`~suittrack.files.atomic_file` for single files: a calibration, a body model, a plot, an export); this module
adds the policy: the checks, the marker. :func:`check_output_file` checks a single file's ``out=`` before any work.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from suittrack import __version__
from suittrack.errors import SuitTrackError
from suittrack.files import atomic_folder

__all__ = ["MARKER", "check_output_file", "check_output_folder", "is_output_of", "mark_complete", "write_folder"]

MARKER = ".suittrack-output.json"
"""The completion marker of an output folder: ``{"command", "version", "completed"}``, written last."""

_LEGACY = {"track": ("run.json", "suittrack-run/1"), "run": ("experiment.json", None), "synth": ("meta.json", None)}
"""Outputs written before the marker existed, recognised by a file of theirs (and its ``format``)."""


def is_output_of(folder: str | os.PathLike, command: str) -> bool:
    """Whether ``folder`` is a finished output of ``command`` (its marker, or the legacy file of that command)."""
    folder = Path(folder)
    marker = folder / MARKER
    if marker.is_file():
        try:
            info = json.loads(marker.read_text())
        except (OSError, ValueError):
            return False
        return isinstance(info, dict) and info.get("command") == command and info.get("completed") is not None
    legacy = _LEGACY.get(command)
    if legacy is None or not (folder / legacy[0]).is_file():
        return False
    if command == "synth" and not (folder / "calibration.toml").is_file():
        return False
    if legacy[1] is None:
        return True
    try:
        return json.loads((folder / legacy[0]).read_text()).get("format") == legacy[1]
    except (OSError, ValueError, AttributeError):
        return False


def mark_complete(folder: str | os.PathLike, command: str) -> Path:
    """Write the completion marker of ``command`` into ``folder`` (last, when everything else is written)."""
    info = {
        "command": command,
        "version": __version__,
        "completed": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    path = Path(folder) / MARKER
    path.write_text(json.dumps(info))
    return path


def _relation(out: Path, source: Path) -> str | None:
    """How ``out`` would hurt ``source`` when replaced (both resolved): a phrase, or None."""
    if out == source:
        return "is the input"
    if source in out.parents:
        return "is inside the input"
    if out in source.parents:
        return "contains the input"
    return None


def _check_parent(out: Path, resolved: Path) -> None:
    """The nearest existing folder above ``out`` must be a writable folder (where ``out`` will be created)."""
    ancestor = resolved.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise SuitTrackError(f"out={out}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise SuitTrackError(f"out={out}: {ancestor} is not writable")


def check_output_folder(
    out: str | os.PathLike, command: str, inputs: Iterable[str | os.PathLike] = (), overwrite: bool = False
) -> Path:
    """Validate an output folder before any work (module docstring); raise :class:`SuitTrackError` if unsafe.

    Args:
        out: the ``out=`` folder.
        command: the writing command (``track``, ``synth``, ``run``), matched against the marker.
        inputs: folders or files the command reads (e.g. the dataset), which ``out`` must neither be, be inside,
            nor contain.
        overwrite: whether an existing previous output of the same command may be replaced.

    Returns:
        ``out`` as a path.
    """
    out = Path(out)
    resolved = out.resolve()
    for source in inputs:
        why = _relation(resolved, Path(source).resolve())
        if why is not None:
            raise SuitTrackError(f"out={out}: {why} ({source}); writing there would delete it, choose another folder")
    if out.exists() and not out.is_dir():
        raise SuitTrackError(f"out={out}: exists and is not a folder")
    _check_parent(out, resolved)
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise SuitTrackError(
                f"out={out}: already exists (pass overwrite=true to replace a previous suittrack-{command} output)"
            )
        if not is_output_of(out, command):
            raise SuitTrackError(
                f"out={out}: exists and is not a finished suittrack-{command} output; refusing to "
                f"replace it (choose another folder or remove it yourself)"
            )
    return out


def _json_format_is(path: Path, format_prefix: str) -> bool:
    """Whether ``path`` is a JSON document whose ``format`` starts with ``format_prefix``."""
    try:
        return str(json.loads(path.read_text()).get("format", "")).startswith(format_prefix)
    except (OSError, ValueError, AttributeError, UnicodeDecodeError):
        return False


def check_output_file(
    out: str | os.PathLike,
    format_prefix: str,
    protected: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike] = (),
    is_ours: Callable[[Path], bool] | None = None,
) -> Path:
    """Validate an output file before any work: not a folder, under a writable folder, not one of ``protected``
    (input files) nor inside one of ``inputs`` (input folders); an existing file is replaced only with ``overwrite``
    and only when it is a previous output of the same kind: ``is_ours(out)``, by default a JSON document whose
    ``format`` starts with ``format_prefix`` (which also names the kind in the messages).

    Returns:
        ``out`` as a path.
    """
    out = Path(out)
    resolved = out.resolve()
    if any(resolved == Path(p).resolve() for p in protected):
        raise SuitTrackError(f"out={out}: is an input of this command; writing there would replace it")
    for source in inputs:
        if _relation(resolved, Path(source).resolve()) is not None:
            raise SuitTrackError(f"out={out}: is inside the input {source}; write it elsewhere")
    if out.is_dir():
        raise SuitTrackError(f"out={out}: is a folder; expected a file name")
    _check_parent(out, resolved)
    if out.exists():
        kind = format_prefix.rstrip("/")
        if not overwrite:
            raise SuitTrackError(f"out={out}: already exists (pass overwrite=true to replace an earlier {kind} output)")
        if not (is_ours(out) if is_ours is not None else _json_format_is(out, format_prefix)):
            raise SuitTrackError(f"out={out}: exists and is not a {kind} file; refusing to replace it")
    return out


@contextlib.contextmanager
def write_folder(
    out: str | os.PathLike, command: str, inputs: Iterable[str | os.PathLike] = (), overwrite: bool = False
) -> Iterator[Path]:
    """Write an output folder of ``command`` atomically: yields an empty hidden temporary folder to fill.

    :func:`check_output_folder` runs first; on normal exit the marker is written into the folder, the checks are
    repeated (another process may have written ``out`` meanwhile), and it is renamed to ``out``
    (:func:`suittrack.files.atomic_folder`: a previous output is moved aside first and removed after; on an
    exception nothing is written and ``out`` is untouched; an ``OSError`` becomes one :class:`SuitTrackError` line).
    """
    inputs = list(inputs)
    out = check_output_folder(out, command, inputs, overwrite)

    def commit(tmp: Path) -> None:
        mark_complete(tmp, command)
        check_output_folder(out, command, inputs, overwrite)

    with atomic_folder(out, commit) as tmp:
        yield tmp
