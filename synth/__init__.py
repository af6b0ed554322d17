"""suittrack's synthetic generator: renders the grid suit with ground truth (the ``suittrack-synth`` app)."""

import suittrack  # noqa: F401  first: the console script's Ctrl-C handler before the heavy imports (suittrack.interrupt)
