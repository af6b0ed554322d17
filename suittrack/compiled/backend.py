"""Which implementation the hot loops use: ``torch`` (eager, any device, differentiable), ``numba`` (the compiled CPU
kernels of this package) or ``auto`` (numba for CPU tensors without gradients where numba imports, torch elsewhere).

The choice is a context (:func:`use`), so that one tracker's ``tracker.kernels`` option applies to its frame step
without being passed through every function; ``auto`` holds outside any :func:`use`.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import os
import types
from collections.abc import Iterator
from pathlib import Path

import torch

from suittrack.errors import SuitTrackError

try:  # numba is a dependency, but the torch path must keep working where it cannot be imported
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None


def _cache_dir() -> str:
    """Where the compiled kernels are cached: a folder named by a hash of this package's sources. numba keys each
    cached function on its own file only, so a kernel that calls one from another file (the rounds call the
    selection, the search, the solver) would otherwise keep a stale copy of it after that file changes."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(here.glob("*.py")):
        digest.update(path.name.encode() + path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(root / "suittrack" / f"numba-{digest.hexdigest()[:16]}")


if numba is not None and "NUMBA_CACHE_DIR" not in os.environ:
    numba.config.CACHE_DIR = _cache_dir()

if numba is not None and "NUMBA_THREADING_LAYER" not in os.environ:
    # numba's own work queue, not OpenMP: on a busy 2-core machine OpenMP's spinning workers made the parallel
    # coarse search 2-3x slower than one thread (measured 127-168 against 63-65 ms); the queue does not spin
    numba.config.THREADING_LAYER = "workqueue"

prange = range if numba is None else numba.prange  # the parallel loop of kernels compiled with parallel=True

__all__ = ["BACKENDS", "available", "use", "active", "njit", "twins", "one_thread", "prange", "threads"]

BACKENDS = ("auto", "torch", "numba")
_current: contextvars.ContextVar[str] = contextvars.ContextVar("suittrack_kernels", default="auto")


def available() -> bool:
    """Whether the compiled kernels can run here (numba imports)."""
    return numba is not None


def njit(fn=None, *, parallel: bool = False):
    """``numba.njit`` with the package's options (cached on disk, no GIL; ``parallel``: its ``prange`` loops run on
    :func:`threads` threads); the plain function without numba. As ``@njit`` or ``@njit(parallel=True)``."""
    if fn is None:
        return lambda f: njit(f, parallel=parallel)
    return fn if numba is None else numba.njit(cache=True, nogil=True, parallel=parallel)(fn)


def twins(fn):
    """A kernel with ``prange`` loops compiled twice: ``(serial, threaded)``, the first without numba's parallel
    runtime, the second on :func:`threads` threads. On one thread the serial twin is the faster (the coarse search's
    scores: 9 against 11-15 ms on 2 cores), so callers pick it where :func:`one_thread` holds, a flag passed down into
    compiled callers. The twins are copies of ``fn`` with their own names, so that numba caches them apart."""
    if numba is None:
        return fn, fn

    def copy(suffix: str):
        g = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__, fn.__closure__)
        g.__qualname__, g.__doc__, g.__module__ = fn.__qualname__ + suffix, fn.__doc__, fn.__module__
        return g

    return njit(copy("_serial")), njit(copy("_threaded"), parallel=True)


def one_thread() -> bool:
    """Whether the parallel kernels run on one thread: pick the serial twin (:func:`twins`). Asked in Python and
    passed into the kernels: numba cannot cache a kernel that asks it itself."""
    return numba is None or numba.get_num_threads() == 1


def check(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else an error naming ``tracker.kernels``."""
    if backend not in BACKENDS:
        raise SuitTrackError(f"tracker.kernels: expected one of {list(BACKENDS)}, got {backend!r}")
    if backend == "numba" and not available():
        raise SuitTrackError("tracker.kernels: 'numba' needs the numba package (pip install numba), which is missing")
    return backend


@contextlib.contextmanager
def use(backend: str) -> Iterator[None]:
    """Run the enclosed code with ``backend`` (one of :data:`BACKENDS`)."""
    token = _current.set(check(backend))
    try:
        yield
    finally:
        _current.reset(token)


def active(*tensors: torch.Tensor) -> bool:
    """Whether the compiled kernels apply to ``tensors`` under the current backend: all on the CPU and none needing
    a gradient (under ``numba`` other tensors are an error: the kernels cannot run on them)."""
    backend = _current.get()
    if backend == "torch" or not available():
        return False
    fits = all(t.device.type == "cpu" and not t.requires_grad for t in tensors)
    if backend == "numba" and not fits:
        raise SuitTrackError(
            "tracker.kernels: 'numba' runs on CPU tensors without gradients; use 'auto' or 'torch' for "
            + ", ".join(sorted({f"{t.device.type}{' (grad)' if t.requires_grad else ''}" for t in tensors}))
        )
    return fits


@contextlib.contextmanager
def threads(count: int) -> Iterator[None]:
    """Run the enclosed code with the parallel kernels on ``count`` threads (at most numba's pool; 0: unchanged)."""
    if numba is None or count <= 0:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(before)
