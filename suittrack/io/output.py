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
  (:func:`remove_stale_temporaries`).

Single files (a calibration, a body model, a plot, an export) are written the same way, by :func:`atomic_file` or,
for several files that stand or fall together, :func:`atomic_files`: under a hidden temporary sibling
(:func:`tmp_sibling`, the extension kept), renamed into place only when every one is complete; no temporary is left
behind, whatever happens. :func:`check_output_file` checks such a file's ``out=`` before any work.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from suittrack import __version__, interrupt
from suittrack.errors import SuitTrackError

__all__ = [
    "MARKER",
    "atomic_file",
    "atomic_files",
    "check_output_folder",
    "write_folder",
    "mark_complete",
    "check_output_file",
    "is_output_of",
    "os_error_line",
    "remove_stale_temporaries",
    "tmp_sibling",
    "write_text_atomic",
]

MARKER = ".suittrack-output.json"
"""The completion marker of an output folder: ``{"command", "version", "completed"}``, written last."""

_LEGACY = {"track": ("run.json", "suittrack-run/1"), "run": ("experiment.json", None), "synth": ("meta.json", None)}
"""Outputs written before the marker existed, recognised by a file of theirs (and its ``format``)."""


def os_error_line(path: str | os.PathLike, exc: OSError) -> str:
    """One line naming ``path`` and the reason of ``exc`` (``errno``'s words: no space left, read-only, ...)."""
    reason = os.strerror(exc.errno) if exc.errno else str(exc)
    return f"{path}: {reason.lower()}"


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


def tmp_sibling(path: str | os.PathLike, suffix: str | None = None) -> Path:
    """The hidden temporary name a file is written under before it is renamed into place:
    ``.<stem>.tmp-<pid><suffix>`` beside it (the extension kept, for writers that insist on theirs; ``suffix``
    replaces it)."""
    path = Path(path)
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix if suffix is None else suffix}")


@contextlib.contextmanager
def atomic_files(paths: Iterable[str | os.PathLike], suffix: str | None = None) -> Iterator[dict[Path, Path]]:
    """Write several files all or none: yields ``{path: temporary sibling}`` (:func:`tmp_sibling`) to write.

    On normal exit every temporary is renamed to its path, in the order given (each must have been written); on an
    exception none is. No temporary is left behind either way; missing parent folders are created first.
    ``suffix`` replaces the temporaries' extension (see :func:`tmp_sibling`).
    """
    tmps = {Path(p): tmp_sibling(p, suffix) for p in paths}
    try:
        for path in tmps:
            path.parent.mkdir(parents=True, exist_ok=True)
        yield tmps
        for path, tmp in tmps.items():
            os.replace(tmp, path)
    finally:
        for tmp in tmps.values():
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Write one file atomically: yields its temporary sibling, renamed to ``path`` on normal exit
    (:func:`atomic_files`); no partial file is ever left under either name."""
    with atomic_files([path], suffix) as tmps:
        yield tmps[Path(path)]


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_file`).

    Returns:
        ``path``.
    """
    with atomic_file(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: someone else's live process
        return True
    return True


def remove_stale_temporaries(out: str | os.PathLike) -> list[Path]:
    """Remove the hidden temporary siblings of ``out`` whose writing process no longer runs (a killed run's).

    Only folders named ``.<name>.tmp-<pid>-*`` or ``.<name>.old-<pid>-*`` next to ``out`` are considered; those of a
    live process (another run writing now) are left alone. Each removal is reported on stderr; one that cannot be
    removed (read-only) is reported and left.

    Returns:
        The folders removed.
    """
    out = Path(out)
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(?:tmp|old)-(\d+)-")
    removed: list[Path] = []
    try:
        siblings = list(out.parent.iterdir())
    except OSError:
        return removed
    for path in siblings:
        m = pattern.match(path.name)
        if not m or not path.is_dir() or path.is_symlink() or _pid_running(int(m.group(1))):
            continue
        try:
            shutil.rmtree(path)
        except OSError as exc:
            print(
                f"warning: {path}: a temporary folder left by an interrupted run (process {m.group(1)}); cannot "
                f"remove it ({os_error_line(exc.filename or path, exc)})",
                file=sys.stderr,
            )
            continue
        print(
            f"warning: removed {path}, a temporary folder left by an interrupted run (process {m.group(1)})",
            file=sys.stderr,
        )
        removed.append(path)
    return removed


def _shown(path: str | os.PathLike | None, tmp: Path, out: Path) -> str:
    """A path inside the temporary folder as the user will know it: under ``out``."""
    if path is None:
        return str(out)
    try:
        return str(out / Path(path).relative_to(tmp))
    except ValueError:
        return str(path)


def _remove(path: Path) -> None:
    """Remove a temporary tree, never raising (a read-only or vanished tree is left as it is)."""
    with contextlib.suppress(OSError):
        shutil.rmtree(path)


@contextlib.contextmanager
def write_folder(
    out: str | os.PathLike, command: str, inputs: Iterable[str | os.PathLike] = (), overwrite: bool = False
) -> Iterator[Path]:
    """Write an output folder atomically: yields an empty hidden temporary folder to fill.

    On normal exit the marker is written into it, the checks of :func:`check_output_folder` are repeated, and it is
    renamed to ``out`` (a previous output of the same command is moved aside first and removed after). On an
    exception the temporary folder is removed and ``out`` is untouched; stale temporary siblings of killed runs are
    removed first (:func:`remove_stale_temporaries`). An ``OSError`` while writing becomes one
    :class:`SuitTrackError` line naming the path and the reason.
    """
    inputs = list(inputs)
    out = check_output_folder(out, command, inputs, overwrite)
    remove_stale_temporaries(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-", dir=out.parent))
    except OSError as exc:
        raise SuitTrackError(f"out={out}: cannot create it ({os_error_line(exc.filename or out, exc)})") from None
    try:
        yield tmp
        interrupt.check()  # a Ctrl-C / SIGTERM that library code swallowed: never commit an interrupted run
        mark_complete(tmp, command)
        check_output_folder(out, command, inputs, overwrite)  # again: another process may have written it meanwhile
        _rename_into_place(tmp, out)
    except OSError as exc:
        with interrupt.deferred():
            _remove(tmp)
        shown = _shown(exc.filename, tmp, out)
        line = os_error_line(shown, exc) if shown != str(out) else os_error_line(out, exc).split(": ", 1)[1]
        raise SuitTrackError(f"out={out}: {line}; nothing was written") from None
    except BaseException:
        with interrupt.deferred():
            _remove(tmp)
        raise


def _rename_into_place(tmp: Path, out: Path) -> None:
    """``tmp`` becomes ``out``; an existing ``out`` (already checked) is moved aside first and removed after."""
    if out.exists():
        trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{os.getpid()}-", dir=out.parent))
        os.rmdir(trash)
        os.rename(out, trash)
        try:
            os.rename(tmp, out)
        except OSError:
            os.rename(trash, out)
            raise
        _remove(trash)
        return
    try:
        os.rename(tmp, out)  # onto a folder that appeared meanwhile: fails unless it is empty
    except OSError as exc:
        if exc.errno in (errno.ENOTEMPTY, errno.EEXIST):
            raise SuitTrackError(
                f"out={out}: was written by another process meanwhile; this run's output was discarded"
            ) from None
        raise
