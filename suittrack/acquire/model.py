"""The suit model from the triangulated grid of a capture in the calibration pose (paper section 5.1).

Two steps, one module each, sharing :mod:`suittrack.acquire.assemble` (joints, front, chain, pose):

- the **bootstrap** (:func:`suittrack.acquire.bootstrap.build_bootstrap_model`): unlabelled crosses and their grid
  links (:class:`suittrack.acquire.match_config.Reconstruction`); the segments come from a template registered to
  them, the rings and meridians from gaps and links;
- the **labelled** step (:func:`suittrack.acquire.labelled.build_labelled_model`): crosses labelled in a model's
  numbering (:class:`~suittrack.acquire.model_config.CrossLabels`), each segment's grid fitted to its labels.

:func:`build_model` runs the one its arguments call for. The pieces: :mod:`.segments` (which segment a cross is
on), :mod:`.bone_fit` (bone lines, cross-sections), :mod:`.labelled_fit` (a segment's grid fitted to labels),
:mod:`.segment_grid` (shape and grid in a segment's frame), :mod:`.clusters` (1-D grouping), :mod:`.pose_fit`.
"""

from __future__ import annotations

import numpy as np

from suittrack.acquire.bootstrap import build_bootstrap_model
from suittrack.acquire.labelled import build_labelled_model
from suittrack.acquire.model_config import AcquiredModel, CrossLabels, ModelConfig
from suittrack.acquire.pose_fit import calibration_pose, fit_pose

__all__ = [
    "AcquiredModel",
    "CrossLabels",
    "ModelConfig",
    "build_bootstrap_model",
    "build_labelled_model",
    "build_model",
    "calibration_pose",
    "fit_pose",
]


def build_model(
    points: np.ndarray, links: np.ndarray, cfg: ModelConfig | None = None, labels: CrossLabels | None = None
) -> AcquiredModel:
    """The bootstrap model from ``points (P, 3)`` and their grid ``links (L, 2)``, or with ``labels`` the labelled
    model (which uses no links): :func:`build_bootstrap_model` or :func:`build_labelled_model`.

    Raises:
        SuitTrackError: a segment without enough crosses, or no margin to measure.
    """
    if labels is None:
        return build_bootstrap_model(points, links, cfg)
    return build_labelled_model(points, labels, cfg)
