"""suittrack: articulated motion capture of a grid-printed bodysuit from calibrated multi-view video."""

from suittrack.errors import SuitTrackError

__version__ = "0.1.0"

__all__ = ["SuitTrackError", "__version__"]
