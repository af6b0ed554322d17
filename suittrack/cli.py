"""The console scripts' former home: their targets are now :mod:`suittrack.apps` (``suittrack.apps.track:main``,
``suittrack.apps.acquire:main``, ``suittrack.apps.export:main``, ``suittrack.apps.view:main``). These names keep
the scripts of an install made before the move working until it is reinstalled (``pip install -e .``)."""

from suittrack.apps.acquire import main as main_acquire
from suittrack.apps.export import main as main_export
from suittrack.apps.track import main
from suittrack.apps.view import main as main_view

__all__ = ["main", "main_acquire", "main_export", "main_view"]
