"""Options and result of the automatic initialisation (:func:`suittrack.initialize.auto_init`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["InitConfig", "InitResult"]


@dataclass
class InitConfig:
    """Options of :func:`auto_init` (the ``init`` section of the tracker app).

    Attributes:
        voxel_m: voxel size of the visual hull, metres; hull_points: surface voxels used (random subset).
        volume: ``(xmin, xmax, ymin, ymax, zmin, zmax)`` world box carved, metres (the capture volume).
        silhouette_delta: grey levels from the background level (the image median) that count as suit.
        min_views: views with a silhouette needed.
        surface_step_m: spacing of the model's surface samples, metres.
        yaw_steps: headings tried, evenly spaced over the full turn.
        truncation_m: ``(start, end)`` chamfer truncation, metres, shrinking geometrically over ``iters``.
        iters: ICP-LM iterations of the global fit.
        keep: best global fits refined limb by limb; the best of them and its turn by 180 degrees go on to the
            grid.
        limb_grid_deg: spacing of the grid of each limb's two widest-ranging angles, degrees.
        wide: tracker options of the first refinement passes (a wide exhaustive search: every translation of its
            grid, ``translation_levels: 1``; coarse to fine, paper_turn's first frame ended turned by 180 degrees;
            on binary edge maps, whose thinned lines pull from further: with grey masks in these passes paper_walk's
            first pose was found 7.2 mm off, a forearm turned about its axis, against 0.54 mm), nested as the
            ``tracker`` section (``{coarse: {angle_deg: 24.0}}``); wide_passes: how many.
        passes: further passes with the tracker's own options.
        explain_px: a detected cross within this many pixels of a model cross is explained by the pose; the
            candidate that explains the most wins.
        prior_weight: the tracker's pull towards the start in these passes (its ``solve.prior_weight``; the start is
            only a fit to the hull, so it pulls little).
        limb_rounds: rounds of the limb search on the grid (step 4; 0: none); limb_hypotheses: hypotheses kept
            per limb grid; limb_min_gain: a round must explain this fraction more crosses, or the search stops.
    """

    voxel_m: float = 0.025
    hull_points: int = 500
    volume: tuple[float, float, float, float, float, float] = (-2.5, 2.5, -2.5, 2.5, -0.1, 2.4)
    silhouette_delta: float = 40.0
    min_views: int = 2
    surface_step_m: float = 0.05
    yaw_steps: int = 12
    truncation_m: tuple[float, float] = (0.2, 0.04)
    iters: int = 20
    keep: int = 2
    limb_grid_deg: float = 20.0
    wide: dict[str, Any] = field(
        default_factory=lambda: {
            "coarse": {
                "translation_m": 0.1,
                "translation_step_m": 0.01,
                "translation_levels": 1,
                "angle_deg": 24.0,
                "angle_step_deg": 3.0,
            },
            "edges": {"mode": "binary"},
        }
    )
    wide_passes: int = 1
    passes: int = 2
    prior_weight: float = 5.0
    explain_px: float = 2.0
    limb_rounds: int = 3
    limb_hypotheses: int = 4
    limb_min_gain: float = 0.01

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any] | None) -> InitConfig:
        """From a (Hydra) mapping; unknown keys raise :class:`SuitTrackError` naming them."""
        doc = dict(doc or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - names)
        if unknown:
            raise SuitTrackError(f"init: unknown option(s) {unknown}; expected some of {sorted(names)}")
        for key in ("volume", "truncation_m"):
            if key in doc:
                doc[key] = tuple(float(x) for x in doc[key])
        if "wide" in doc:
            doc["wide"] = {k: dict(v) if isinstance(v, Mapping) else v for k, v in dict(doc["wide"] or {}).items()}
        return cls(**doc)


@dataclass
class InitResult:
    """The outcome of :func:`auto_init`.

    Attributes:
        pose: ``(D,)`` float64, the chosen pose (None when nothing could be fitted).
        ok: the tracker accepts the pose (not lost).
        reason: why ``ok`` is false ('' otherwise).
        good_fraction, residual_px: the tracker's statistics of the chosen pose on the frame.
        candidates: poses refined on the grid (the global fit, its turn, the limb hypotheses); seconds: wall time;
        explained: per candidate, the detected crosses it explains; score: those of the chosen pose.
    """

    pose: np.ndarray | None
    ok: bool
    reason: str = ""
    good_fraction: float = 0.0
    residual_px: float = math.inf
    candidates: int = 0
    seconds: float = 0.0
    explained: list[int] = field(default_factory=list)
    score: int = 0
