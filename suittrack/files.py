"""Files and folders written aside and renamed into place: a reader never sees a partial file under its name.

The lowest layer of writing (it imports nothing of the package but :mod:`suittrack.errors` and
:mod:`suittrack.interrupt`), so the geometry, the body model, the evaluation and the readers and writers of
:mod:`suittrack.io` all write through it:

* :func:`atomic_file` writes one file, :func:`atomic_files` several that stand or fall together: under hidden
  temporary siblings (:func:`tmp_sibling`, the extension kept), renamed into place only when every one is complete;
  no temporary is left behind, whatever happens. :func:`write_text_atomic` is the one-line case.
* :func:`atomic_folder` writes a folder: a hidden sibling ``.<name>.tmp-<pid>-<random>`` is filled, a ``commit``
  callback runs on it (the output-folder policy of :mod:`suittrack.io.output` writes its marker and repeats its
  checks there), then it is renamed into place; ``os.rename`` onto a non-empty folder fails, so a concurrent writer
  loses cleanly instead of silently replacing the other's output. Hidden siblings ``.<name>.tmp-<pid>-*`` (and
  ``.<name>.old-<pid>-*``) left by a killed run (its process ``pid`` no longer runs on this machine) are removed
  first, with a warning (:func:`remove_stale_temporaries`).
* :func:`os_error_line` turns an ``OSError`` into the one line the apps print.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from suittrack import interrupt
from suittrack.errors import SuitTrackError

__all__ = [
    "atomic_file",
    "atomic_files",
    "atomic_folder",
    "os_error_line",
    "remove_stale_temporaries",
    "tmp_sibling",
    "write_text_atomic",
]


def os_error_line(path: str | os.PathLike, exc: OSError) -> str:
    """One line naming ``path`` and the reason of ``exc`` (``errno``'s words: no space left, read-only, ...)."""
    reason = os.strerror(exc.errno) if exc.errno else str(exc)
    return f"{path}: {reason.lower()}"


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
def atomic_folder(out: str | os.PathLike, commit: Callable[[Path], None] | None = None) -> Iterator[Path]:
    """Write a folder atomically: yields an empty hidden temporary sibling of ``out`` to fill.

    On normal exit ``commit(tmp)`` runs (it may write a last file or raise to refuse), then the folder is renamed to
    ``out`` (an existing ``out`` is moved aside first and removed after). On an exception the temporary folder is
    removed and ``out`` is untouched; stale temporary siblings of killed runs are removed first
    (:func:`remove_stale_temporaries`). An ``OSError`` while writing becomes one :class:`SuitTrackError` line naming
    the path and the reason; an interrupt (Ctrl-C, SIGTERM) that library code swallowed is never committed.
    """
    out = Path(out)
    remove_stale_temporaries(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-", dir=out.parent))
    except OSError as exc:
        raise SuitTrackError(f"out={out}: cannot create it ({os_error_line(exc.filename or out, exc)})") from None
    try:
        yield tmp
        interrupt.check()  # a Ctrl-C / SIGTERM that library code swallowed: never commit an interrupted run
        if commit is not None:
            commit(tmp)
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
