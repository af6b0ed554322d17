"""Studies and the end-to-end ``suittrack-run`` / ``suittrack-report`` apps."""

import suittrack  # noqa: F401  first: the console script's Ctrl-C handler before the heavy imports (suittrack.interrupt)
