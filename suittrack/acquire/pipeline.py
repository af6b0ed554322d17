"""Model acquisition end to end: crosses in every view -> 3-D grid -> suit model, refined by the model itself.

1. :func:`suittrack.acquire.crosses.detect_crosses` in every view, its optical blur first estimated and undone
   (:mod:`suittrack.acquire.deblur`; the bias correction's renders, step 5, go through the same deconvolution).
2. :func:`suittrack.acquire.matching.reconstruct`: matched, triangulated, linked crosses (the *bootstrap*:
   conservative, so it misses crosses seen at grazing angles and parts of the arms, but few of its points are
   wrong).
3. :func:`suittrack.acquire.bootstrap.build_bootstrap_model` on the bootstrap.
4. ``passes`` times: the model's crosses at its calibration pose are projected into every view that sees them
   (analytic self-occlusion, :func:`suittrack.body.visibility.visible_points`) and each takes the mutually
   nearest detection within ``assoc_px``; every cross with two or more detections is triangulated (DLT, then
   Gauss-Newton on the reprojection error, observations over ``matching.max_reproj_px`` dropped) and the model
   is rebuilt from these labelled crosses. The labels come from the model, so the grid's periodicity no longer
   matters: only the model's error (a few millimetres after the bootstrap) has to stay under half the spacing.
5. *Bias correction by synthesis* (with a ``renderer``, ``debias_passes`` times): the detector is biased where the
   grid is not a symmetric cross: a T-junction at a segment's end ring or at a silhouette, a cross seen at a
   grazing angle, an oblique corner (measured: T's along their stem up to 1.3 px, at facing cos 0.4-0.6). The
   bias depends on the local geometry, which the model now knows to a millimetre or two. So the model is
   rendered at its calibration pose, the same detector is run on those images, and each rendered detection
   matched to a model cross (same number of arms, within ``debias_px`` of its projection) gives that cross's
   bias in that view: its detection minus its projection. The capture's detections are corrected by it and the
   crosses re-triangulated; all but the last pass rebuild the model from them and measure again.
6. The 3-D grid graph: two crosses are linked when they are neighbours on a ring or a meridian and some view
   links their detections.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from suittrack.acquire.arm_scale import bootstrap_with_arm_scale
from suittrack.acquire.association import (
    added_rings,
    align_segments,
    associate,
    grid_links,
    measure,
    model_crosses,
    with_end_rings,
)
from suittrack.acquire.config import AcquireConfig, Acquisition, Renderer
from suittrack.acquire.crosses import ViewCrosses, detect_crosses
from suittrack.acquire.debias import debias
from suittrack.acquire.deblur import ViewDeblur, view_deblur
from suittrack.acquire.labelled import build_labelled_model
from suittrack.acquire.matching import reconstruct
from suittrack.acquire.model_config import AcquiredModel, CrossLabels, ModelConfig
from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = [
    "AcquireConfig",
    "Acquisition",
    "Renderer",
    "acquire",
    "align_segments",
    "associate",
    "debias",
    "grid_links",
    "measure",
    "model_crosses",
    "with_end_rings",
]


def _rebuild(
    model: BodyModel, X: np.ndarray, seg: np.ndarray, ring: np.ndarray, mer: np.ndarray, cfg: ModelConfig
) -> AcquiredModel:
    """The model rebuilt from crosses ``X (P, 3)`` labelled in ``model``'s numbering."""
    counts = {sg.name: len(sg.grid.rings) for sg in model.suit.segments}
    mcounts = {sg.name: len(sg.grid.meridians) for sg in model.suit.segments}
    return build_labelled_model(X, CrossLabels(seg, ring, mer, counts, mcounts), cfg)


def _detect(
    cameras: Cameras, images: np.ndarray | list[np.ndarray], cfg: AcquireConfig
) -> tuple[list[ViewCrosses], list[ViewDeblur]]:
    """The crosses of every view (step 1), each view's blur undone first (:mod:`suittrack.acquire.deblur`), with the
    capture's inputs checked.

    Raises:
        SuitTrackError: fewer than two cameras, as many images as cameras, crosses in fewer than two views.
    """
    V = len(cameras)
    if V < 2:
        raise SuitTrackError(f"acquisition needs at least two calibrated cameras, got {V}")
    if len(images) != V:
        raise SuitTrackError(f"acquisition: {V} cameras but {len(images)} images")
    deblurs = [view_deblur(np.asarray(im), cfg.deblur) for im in images]
    detections = [
        detect_crosses(d.apply(np.asarray(im)), d.crosses(cfg.crosses, cfg.deblur)) for d, im in zip(deblurs, images)
    ]
    counts = [len(d) for d in detections]
    if sum(counts) == 0:
        raise SuitTrackError(
            "acquisition: no grid crosses were found in any view (is the suit in the images, "
            f"lines brighter than acquire.crosses.threshold={cfg.crosses.threshold}?)"
        )
    if sum(1 for n in counts if n) < 2:
        raise SuitTrackError(f"acquisition: grid crosses were found in only one view ({counts}); two are needed")
    return detections, deblurs


def _as_captured(renderer: Renderer, deblurs: list[ViewDeblur], blurred: bool) -> Renderer:
    """``renderer`` whose views are deconvolved as the capture's were (blurred by the capture's sigma first, unless
    the renderer blurs them itself: ``blurred``), so that the bias correction measures the detector on what it saw."""

    def render(model: BodyModel, pose: np.ndarray) -> list[np.ndarray]:
        images = renderer(model, pose)
        return [
            d.apply(im if blurred or d.sigma == 0 else cv2.GaussianBlur(im, (0, 0), d.sigma))
            for d, im in zip(deblurs, images)
        ]

    return render


def _labelled_passes(
    am: AcquiredModel,
    cameras: Cameras,
    detections: list[ViewCrosses],
    cfg: AcquireConfig,
    info: dict[str, Any],
    say: Callable[[str], None],
) -> AcquiredModel:
    """Step 4: ``len(cfg.assoc_px)`` passes of the model's crosses measured and the model rebuilt from them (each
    pass's diagnostics into ``info``)."""
    if len(cfg.assoc_px) != len(cfg.assoc_mm) or not cfg.assoc_px:
        raise SuitTrackError(
            f"acquire.assoc_px, acquire.assoc_mm: expected lists of one length, got {cfg.assoc_px}, {cfg.assoc_mm}"
        )
    for k in range(len(cfg.assoc_px)):
        probe = with_end_rings(am.model, am.info["weak_segments"])
        X, _obs, _err, seg, ring, mer = measure(
            probe, am.pose, cameras, detections, cfg, am.info["weak_segments"], k, added_rings(am.model, probe)
        )
        am = _rebuild(am.model, X, seg, ring, mer, cfg.model)
        info[f"pass{k + 1}"] = am.info
        say(
            f"pass {k + 1}: {len(X)} crosses, forward from {am.info['forward_from']}; crosses {am.info['crosses']}, "
            f"rings {am.info['rings']}"
        )
    if {"torso", "thigh_l", "thigh_r"} & set(am.info["weak_segments"]):
        raise SuitTrackError(
            f"acquisition: too few crosses were reconstructed to measure {am.info['weak_segments']} "
            f"(crosses per segment: {am.info['crosses']})"
        )
    return am


@dataclass
class _Measured:
    """The final measurement: the model, the crosses ``points (P, 3)``, ``obs (P, V)``, ``residual (P, V)``, their
    labels ``(P,)`` and the subtracted detector ``bias (P, V, 2)``."""

    am: AcquiredModel
    points: np.ndarray
    obs: np.ndarray
    residual: np.ndarray
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    bias: np.ndarray


def _final_measurement(
    am: AcquiredModel,
    cameras: Cameras,
    detections: list[ViewCrosses],
    cfg: AcquireConfig,
    renderer: Renderer | None,
    info: dict[str, Any],
    say: Callable[[str], None],
    deblurs: list[ViewDeblur],
) -> _Measured:
    """The model's crosses measured with the last pass's gates, then corrected by synthesis (step 5, with a
    ``renderer``): all but the last correction rebuild the model and measure again."""
    weak, last = am.info["weak_segments"], len(cfg.assoc_px) - 1
    X, obs, err, seg, ring, mer = measure(am.model, am.pose, cameras, detections, cfg, weak, last)
    bias = np.full(obs.shape + (2,), np.nan)
    passes = cfg.debias_passes if renderer is not None else 0
    for k in range(passes):
        assert renderer is not None
        keep, X, obs, err, bias = debias(
            am.model,
            am.pose,
            cameras,
            detections,
            X,
            obs,
            (seg, ring, mer),
            renderer,
            cfg,
            [d.crosses(cfg.crosses, cfg.deblur) for d in deblurs],
        )
        seg, ring, mer = seg[keep], ring[keep], mer[keep]
        say(
            f"bias correction {k + 1}: {len(X)} crosses, {np.isfinite(bias[..., 0]).sum()} of "
            f"{(obs >= 0).sum()} observations corrected, median reprojection error {np.nanmedian(err):.3f} px"
        )
        if k + 1 < passes:  # a model from the corrected crosses, and its crosses measured again
            am = _rebuild(am.model, X, seg, ring, mer, cfg.model)
            info[f"debias{k + 1}"] = am.info
            X, obs, err, seg, ring, mer = measure(am.model, am.pose, cameras, detections, cfg, weak, last)
    return _Measured(am, X, obs, err, seg, ring, mer, bias)


def _quiet(*args: Any, **kwargs: Any) -> None:
    """A ``print`` that prints nothing."""


def _check_labelled(am: AcquiredModel) -> None:
    """Warn (attributed to :func:`acquire`'s caller) of segments kept with the template's proportions; raise where
    the suit's front could not be told from its back."""
    if am.info["weak_segments"]:  # kept with the template's proportions, and said so
        warnings.warn(
            f"acquisition: segments {am.info['weak_segments']} had too few crosses to be measured and keep "
            f"the template's proportions (crosses per segment: {am.info['crosses']})",
            stacklevel=3,
        )
    if am.info["forward_from"] == "provisional":
        bends = ", ".join(f"{b:.1f}" for b in am.info["elbow_bend_deg"]) or "not measured"
        raise SuitTrackError(
            f"acquisition: cannot tell the suit's front from its back (elbow bends: {bends} deg); "
            "pass acquire.model.forward=[x, y, z], the direction the person faces"
        )


def acquire(
    cameras: Cameras,
    images: np.ndarray | list[np.ndarray],
    cfg: AcquireConfig | None = None,
    progress: bool = False,
    renderer: Renderer | None = None,
) -> Acquisition:
    """Acquire the suit model from one multi-view frame of the calibration pose (module docstring).

    Args:
        cameras: the calibrated rig (``V`` views).
        images: ``V`` grey images ``(H, W)`` uint8, one per camera.
        cfg: :class:`AcquireConfig`.
        progress: print one line per stage.
        renderer: renders a body model at a pose in every camera, for the bias correction (step 5); ``None``
            skips it (the apps build it with the factory named by ``cfg.debias_renderer``).

    Returns:
        The :class:`Acquisition`.

    Raises:
        SuitTrackError: fewer than two cameras, no crosses in any view, too little of the grid reconstructed.
    """
    cfg = cfg or AcquireConfig()
    detections, deblurs = _detect(cameras, images, cfg)
    say = print if progress else _quiet
    if any(d.sigma for d in deblurs):
        say(f"blur undone per view (Gaussian sigma, px): {[round(d.sigma, 2) for d in deblurs]}")
        if renderer is not None:
            renderer = _as_captured(renderer, deblurs, cfg.debias_blur_px > 0)
    say(f"crosses per view: {[len(d) for d in detections]}")
    boot = reconstruct(cameras, images, detections, cfg.matching, [d.sigma > 0 for d in deblurs])
    say(f"bootstrap: {len(boot.points)} crosses, {len(boot.links)} links")
    am = bootstrap_with_arm_scale(boot.points, boot.links, cameras, detections, cfg.model)
    if "arm_scale" in am.info:
        say(f"bootstrap: arms placed with the template's lengths times {am.info['arm_scale']}")
    info: dict[str, Any] = {"bootstrap": am.info, "deblur_px": [d.sigma for d in deblurs]}
    am = _labelled_passes(am, cameras, detections, cfg, info, say)
    _check_labelled(am)
    m = _final_measurement(am, cameras, detections, cfg, renderer, info, say, deblurs)
    links = grid_links(m.segment, m.ring, m.meridian, m.obs, m.am.model, detections)
    return Acquisition(
        m.am.model,
        m.am.pose,
        m.points,
        m.segment,
        m.ring,
        m.meridian,
        m.obs,
        m.residual,
        m.bias,
        links,
        detections,
        boot,
        info,
    )
