"""The settings of the grid-cross detectors (:class:`CrossConfig`): the acquisition's
(:mod:`suittrack.acquire.crosses`) and the tracker's (:mod:`suittrack.track.crosses`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CrossConfig"]


@dataclass
class CrossConfig:
    """Cross detector settings. Lengths are in pixels, grey levels in 0-255, angles in degrees.

    Attributes:
        threshold: grey level separating the white lines from the black suit and the grey background (the
            binarisation's where ``local_threshold`` is off; the arms' floor on the circle profiles).
        local_threshold: binarise the grid by the lines' ridge contrast (:func:`line_mask`: brighter than both
            sides), measured around each pixel, instead of at the fixed ``threshold``: blur dims the lines and fills
            the black between them in, so that a fixed level either loses the lines or merges the crossings into
            blobs. Off by default: on sharp captures it costs the acquisition accuracy (clean joints max 1.7 -> 4.0
            mm); for blurred ones, with ``fallback_radii`` (4, 3, 5, 6) (see ``tests/acquire/test_crosses.py``).
        min_contrast: grey levels; a pixel brighter than its two sides by less than this (the background, flat or
            beside the suit; noise) is not a line.
        line_fraction: nor is one whose ridge contrast is under this fraction of the largest within
            ``contrast_radius`` (the lines' local contrast): the faint ridges of blur's and noise's tails.
        ridge_reach: px: each side of a line pixel is its darkest grey within this distance (past half the widest
            line, ``max_line_width``, blurred).
        contrast_radius: radius (px) of the disk over which the lines' local contrast is the largest ridge contrast
            (about one grid spacing).
        sharp_fraction: where the lines' local contrast is at least this fraction of ``sharp_contrast`` they are
            sharp, and binarised at the fixed ``threshold`` even with ``local_threshold``.
        sharp_contrast: the printed lines' contrast over the suit on a sharp capture (240 - 15): with
            ``local_threshold``, the minimum scores apply in proportion to the lines' local contrast over it (at most
            1), as blur lowers the contrast of the lines and their crosses alike.
        presmooth_sigma: Gaussian sigma (px) applied before thresholding, against image noise; 0 disables.
        min_blob_area: white 8-connected components of fewer pixels are dropped.
        max_line_width: white areas that contain a disk of this diameter (px, rounded to an odd integer) are not
            grid lines and are dropped before thinning.
        cluster_radius: seed pixels within about ``2 * cluster_radius + 1`` px form one candidate cross.
        arm_sigma: Gaussian sigma (px) of the blurred grey image the arms and ridge centres are sampled on (small:
            lines 1-2 px wide, as on foreshortened limbs, stay above the threshold).
        start_sigma: Gaussian sigma (px) of the blurred grey image whose brightest pixel near the seeds is where a
            candidate's refinement starts (wider than ``arm_sigma``: image noise does not move it along a line).
        peak_sigma: Gaussian sigma (px) of the blurred grey image whose quadratic peak gives the final position
            of four-armed crosses (rounder than with ``arm_sigma``, so less biased where the cross is rotated).
        peak_search: a candidate starts at the brightest ``start_sigma`` pixel within this many px of its seeds.
        peak_half: half size (px) of the window the quadratic is fitted to (``2 peak_half + 1`` square).
        arm_radius: radius (px) of the circle on which the arms are found, first try.
        fallback_radii: radii tried, in order, for candidates not settled at ``arm_radius`` (see
            :mod:`suittrack.acquire.crosses`, step 4): a larger circle past a bright blob, a smaller one where the
            grid is foreshortened or a silhouette cuts the arms short (add larger ones, e.g. 5 and 6, on blurred
            captures, where blur fills the gaps between the arms near the cross; on sharp ones they cost the
            acquisition accuracy); the ridge distances below scale with the radius.
        arm_samples: samples on that circle.
        ray_width: an arm must be bright (above the circle's level) all along its ray from the centre to the
            circle, within this many px to either side; arcs that are not are another line passing by, not arms.
        max_bend_deg: opposite arms may deviate from a straight line by this much (four arms, T's through line).
        corner_deg: ``(min, max)`` angle between the two arms of a corner.
        corner_seed_max_deg: two-armed skeleton pixels whose arms are less than this far apart (and not a corner)
            are tried as the inside of a rounded-off corner (see ``suittrack.acquire.crosses``).
        tee_distance: distance (px) from a T at which the through line's ridge centres are measured.
        stem_distances: distances (px) from a T at which its stem's ridge centres are measured.
        ell_distances: distances (px) from a corner at which each arm's ridge centres are measured.
        refine_iterations: arm-and-intersection refinement passes.
        max_link_deviation: a link's skeleton path may stray this far (px) from the segment between its crosses.
        min_score: candidates whose score is below this are rejected.
        min_score_partial: T-junction and corner candidates whose score is below this are rejected too.
        min_score_unsettled: T-junctions whose refinement took the lines' intersection at no radius (so their
            position is the blurred peak's, off the true one) are rejected under this score.
        merge_distance: of two accepted crosses closer than this (px), the lower-scored one is dropped (its links
            go to the other).
    """

    threshold: float = 128.0
    local_threshold: bool = False
    min_contrast: float = 20.0
    line_fraction: float = 0.2
    contrast_radius: int = 12
    ridge_reach: int = 6
    sharp_contrast: float = 225.0
    sharp_fraction: float = 0.75
    presmooth_sigma: float = 0.8
    min_blob_area: int = 12
    max_line_width: float = 9.0
    cluster_radius: int = 1
    arm_sigma: float = 0.6
    start_sigma: float = 1.0
    peak_sigma: float = 1.7
    peak_search: int = 1
    peak_half: int = 1
    arm_radius: float = 3.5
    fallback_radii: tuple[float, ...] = (4.0, 3.0)
    arm_samples: int = 32
    ray_width: float = 0.8
    max_bend_deg: float = 45.0
    corner_deg: tuple[float, float] = (50.0, 130.0)
    corner_seed_max_deg: float = 160.0
    tee_distance: float = 3.0
    stem_distances: tuple[float, float] = (2.0, 3.5)
    ell_distances: tuple[float, float] = (1.5, 3.0)
    refine_iterations: int = 2
    max_link_deviation: float = 1.5
    min_score: float = 0.1
    min_score_partial: float = 0.15
    min_score_unsettled: float = 0.3
    merge_distance: float = 1.5
