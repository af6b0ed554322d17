"""suittrack's synthetic generator: renders the grid suit with ground truth (the ``suittrack-synth`` app)."""
