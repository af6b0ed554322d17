"""suittrack: articulated motion capture of a grid-printed bodysuit from calibrated multi-view video."""

import os as _os
import sys as _sys

from suittrack.errors import SuitTrackError

__version__ = "0.1.0"

__all__ = ["SuitTrackError", "__version__"]

if _sys.argv and _os.path.basename(_sys.argv[0]).startswith("suittrack-"):
    # A console script (suittrack-track, ...): Ctrl-C / SIGTERM during the imports that follow give one line, no
    # traceback (suittrack.interrupt). Imported as a library, the process's signal handlers are left alone.
    from suittrack.interrupt import install_startup as _install_startup

    _install_startup()
