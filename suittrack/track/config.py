"""Tracker options: one dataclass, the ``tracker`` config group (``configs/tracker/default.yaml`` is tested equal to
its defaults)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from suittrack import compiled
from suittrack.errors import SuitTrackError

__all__ = ["TrackerConfig"]


@dataclass
class TrackerConfig:
    """Tracker options (the ``tracker`` config group).

    Attributes:
        edge_mode: ``binary`` (threshold + thinning, as the paper) or ``grey`` (ViSP's grey-level masks).
        threshold: grey level of the binary threshold.
        orientations: number of masks in the oriented bank (the paper's 72).
        mask_size: mask size (5).
        line_width_px: line width on screen assumed by the grey masks.
        mask_threshold: minimum mask response of a match; ``None``: 0.3 (binary) or 0.08 (grey).
        mu: ViSP's contrast bounds ``(mu1, mu2)`` on the ratio of new to previous response.
        search_range: ``J``, the largest search half-range along a normal, pixels.
        site_choice: which candidate of a site's search wins: ``strongest`` (eq. 1, ViSP: the largest response plus
            the previous one) or ``nearest`` (the local maximum of the response nearest to the prediction). On a
            periodic grid ``strongest`` picks any line in reach; ``nearest`` keeps the line the prediction is on
            as long as the prediction is off by less than half the spacing, however far the search reaches.
        spacing_fraction: a site's range is at most this fraction of the projected spacing of its grid lines.
        min_spacing_px: sites whose neighbouring line is closer on screen are not used.
        site_step_px: distance between sites along a projected curve.
        curve_step_m: sampling of the model curves before the on-screen selection, metres.
        cross_margin: sites closer to a cross than this many line widths are not used.
        crease_margin: sites closer to a crease of the surface (a box's vertical edge, where the projected line
            bends) than this many line widths, along the perimeter, are not used (no effect on cylinders).
        min_cos: sites must face the camera: ``cos(normal, view ray) > min_cos``.
        rounds: new-site rounds per frame; gn_iters: Gauss-Newton steps per round, matches held fixed.
        prior: ``constant_velocity`` or ``none`` (prediction between frames).
        damping: Levenberg-Marquardt relative damping; ridge: absolute damping.
        robust: use Tukey weights (else least squares); min_sigma_px: floor of the robust scale.
        prior_weight: pull of every joint angle towards its predicted value (px^2 per rad^2): it holds limbs that
            few sites see. max_step_rad: largest change of a joint angle per Gauss-Newton step.
        lost_good_fraction, lost_residual_px: failure thresholds. lost_sigma_px: a frame is also lost when the
            robust scale (1.4826 MAD) of its normal residuals exceeds this: on an image of pure noise every site
            finds some "edge" and the weights keep most, but the residuals spread over the search range (a tracked
            frame: 0.3 px, the floor). segment_min_sites: a segment with fewer candidate sites is ``unseen``
            (not judged); one with more is lost by the good-fraction and residual tests on its own sites.
        roi_margin_px: margin of the edge-map region around the projected body.
        coarse_search: before the fine rounds, correct the prediction by exhaustive search: the root translation on a
            horizontal grid (+-coarse_translation_m, step coarse_translation_step_m), then every other coordinate in
            chain order (+-coarse_angle_deg, step coarse_angle_step_deg; the root rotation about the vertical
            included), each hypothesis scored by the summed grey ridge-mask response of the sites it moves, at their
            exact projections, in all views. A shift of one grid period fits one view but not the others, so
            the multi-view score tells the periods apart where a local search cannot.
            coarse_vertical_m: before the horizontal grid, the root's height on a line from the last frame's
            height to the predicted one, +-this (steps of half ``coarse_translation_step_m``; 0: off). At twice the
            walking speed the pelvis's bob departs from a constant-velocity prediction by up to 52 mm at a heel
            strike, but never from the last height by more than ~20 mm. The margin stays under half the ring
            spacing: every view sees a vertical shift by one ring alike, so the score cannot tell.
            coarse_site_stride: use every k-th site for the scores; coarse_blur_px: blur of the grey image they are
            scored in: 3 px tolerates a model that departs from the suit (10 mm cross jitter and 3 % dimension
            error: MPJPE 17.5 mm, against 137 mm at 1 px) and costs nothing on the exact model (2.46 against 2.43 mm).
        outlines: also track the segments' outlines (occluding contours) with step masks on the grey image;
            they are not periodic, so their search may reach ``outline_range`` pixels and tell one grid line
            from the next. outline_step_m: their spacing along the bone; outline_threshold: minimum |response|;
            outline_blur_px: blur of the grey image they are matched in (it averages the grid away).
            Off by default: on the default renders (suit mean grey ~85 against a 115 background) the blurred
            outline is too weak and the matches scatter (measured: median |offset| 5.7 px from the predicted
            contour, which is within 0.4 px of the rendered silhouette).
        threads: intra-op threads of torch and OpenCV during each frame step (restored after it); 0 leaves them
            as they are. 1 is the default by measurement on 2 cores: on an idle machine 2 threads gain ~5 % at B=1, on
            a busy one they lose ~20x (2.2 s against 0.25 s a frame: the intra-op workers spin on a shared core).
        kernel_threads: threads of the compiled kernels' parallel loops (the coarse scores, the site selection, the
            mask responses, the thinning; numba's work queue, which does not spin on a busy core); 0: all cores.
        kernels: the hot loops' implementation: ``numba`` (the compiled CPU kernel of
            :mod:`suittrack.compiled`), ``torch`` (eager, any device) or ``auto`` (numba on the CPU where it
            imports, torch elsewhere). Both give the same results to float rounding.
    """

    edge_mode: str = "binary"
    threshold: float = 150.0
    orientations: int = 72
    mask_size: int = 5
    line_width_px: float = 2.0
    mask_threshold: float | None = None
    mu: tuple[float, float] = (0.5, 0.5)
    search_range: int = 6
    site_choice: str = "strongest"
    spacing_fraction: float = 0.45
    min_spacing_px: float = 4.0
    site_step_px: float = 5.0
    curve_step_m: float = 0.004
    cross_margin: float = 1.0
    crease_margin: float = 1.5
    min_cos: float = 0.25
    rounds: int = 3
    gn_iters: int = 3
    prior: str = "constant_velocity"
    damping: float = 1e-3
    ridge: float = 1e-3
    robust: bool = True
    prior_weight: float = 200.0
    max_step_rad: float = 0.15
    min_sigma_px: float = 0.3
    lost_good_fraction: float = 0.4
    lost_residual_px: float = 2.5
    lost_sigma_px: float = 1.5
    segment_min_sites: int = 12
    roi_margin_px: int = 24
    coarse_search: bool = True
    coarse_translation_m: float = 0.06
    coarse_translation_step_m: float = 0.01
    coarse_angle_deg: float = 12.0
    coarse_angle_step_deg: float = 2.0
    coarse_site_stride: int = 2
    coarse_vertical_m: float = 0.03
    coarse_blur_px: float = 3.0
    outlines: bool = False
    outline_range: int = 10
    outline_step_m: float = 0.02
    outline_threshold: float = 0.02
    outline_blur_px: float = 4.0
    threads: int = 1
    kernel_threads: int = 0
    kernels: str = "auto"

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> "TrackerConfig":
        """From a (Hydra) mapping; unknown keys are an error naming them."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"tracker: unknown option(s) {unknown}; expected some of {sorted(names)}")
        if "mu" in cfg:
            cfg["mu"] = tuple(cfg["mu"])
        out = cls(**cfg)
        if out.site_choice not in ("strongest", "nearest"):
            raise SuitTrackError(f"tracker.site_choice: expected 'strongest' or 'nearest', got {out.site_choice!r}")
        if out.prior not in ("constant_velocity", "none"):
            raise SuitTrackError(f"tracker.prior: expected 'constant_velocity' or 'none', got {out.prior!r}")
        compiled.backend.check(out.kernels)
        for name in ("threads", "kernel_threads"):
            value = getattr(out, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise SuitTrackError(f"tracker.{name}: expected an integer >= 0, got {value!r}")
        if out.search_range < 1 or out.orientations < 1 or out.rounds < 1 or out.gn_iters < 1:
            raise SuitTrackError("tracker: search_range, orientations, rounds and gn_iters must be >= 1")
        return out
