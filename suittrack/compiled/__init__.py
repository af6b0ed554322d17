"""The compiled CPU fast path: numba kernels of the tracker's hot loops, each equal to its torch code to float
rounding, and the switch between them (:mod:`~suittrack.compiled.backend`)."""

from suittrack.compiled.backend import active, available, use

__all__ = ["active", "available", "use"]
