"""Evaluation against ground truth: error metrics (:mod:`suittrack.eval.metrics`) and plots
(:mod:`suittrack.eval.plots`)."""

from suittrack.eval.metrics import evaluate, geodesic_angle, mpjpe

__all__ = ["evaluate", "geodesic_angle", "mpjpe"]
