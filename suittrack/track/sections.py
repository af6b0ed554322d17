"""The tracker's option sections, one frozen dataclass per stage (``tracker.edges``, ``tracker.sites``, ...), nested
in :class:`~suittrack.track.config.TrackerConfig`, which documents how they are read and checked."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "EdgeConfig",
    "SiteConfig",
    "SearchConfig",
    "SolveConfig",
    "CoarseConfig",
    "OutlineConfig",
    "LossConfig",
    "CrossesConfig",
    "StartConfig",
    "RefindConfig",
    "RefitConfig",
]


@dataclass(frozen=True)
class EdgeConfig:
    """Edge maps and the oriented mask bank (``tracker.edges``).

    Attributes:
        mode: ``grey`` (ViSP's grey-level masks) or ``binary`` (threshold + thinning, as the paper).
        threshold: grey level of the binary threshold.
        orientations: number of masks in the oriented bank (the paper's 72).
        mask_size: mask size (5).
        line_width_px: line width on screen assumed by the grey masks.
        roi_margin_px: margin of the edge-map region around the projected body.
    """

    mode: str = "grey"
    threshold: float = 150.0
    orientations: int = 72
    mask_size: int = 5
    line_width_px: float = 2.0
    roi_margin_px: int = 24


@dataclass(frozen=True)
class SiteConfig:
    """Which points of the model's grid curves become sites (``tracker.sites``).

    Attributes:
        step_px: distance between sites along a projected curve.
        curve_step_m: sampling of the model curves before the on-screen selection, metres.
        spacing_fraction: a site's search range is at most this fraction of the projected spacing of its grid lines.
        min_spacing_px: sites whose neighbouring line is closer on screen are not used.
        cross_margin: sites closer to a cross than this many line widths are not used.
        crease_margin: sites closer to a crease of the surface (a box's vertical edge, where the projected line
            bends) than this many line widths, along the perimeter, are not used (no effect on cylinders).
        min_cos: sites must face the camera: ``cos(normal, view ray) > min_cos``.
        reselect: select the sites anew in every round of a frame; false: select them in the first round only and
            carry them into the later rounds, each re-projected at the new pose (its pixel, normal, mask and range;
            those that leave the image or whose range closes dropped), as the rounds move the pose by a millimetre
            or less.
    """

    step_px: float = 5.0
    curve_step_m: float = 0.004
    spacing_fraction: float = 0.45
    min_spacing_px: float = 4.0
    cross_margin: float = 1.0
    crease_margin: float = 1.5
    min_cos: float = 0.25
    reselect: bool = True


@dataclass(frozen=True)
class SearchConfig:
    """The 1-D moving-edge search along each site's normal (``tracker.search``).

    Attributes:
        range: ``J``, the largest search half-range along a normal, pixels.
        choice: which candidate of a site's search wins: ``strongest`` (eq. 1, ViSP: the largest response plus
            the previous one) or ``nearest`` (the local maximum of the response nearest to the prediction). On a
            periodic grid ``strongest`` picks any line in reach; ``nearest`` keeps the line the prediction is on
            as long as the prediction is off by less than half the spacing, however far the search reaches.
        mask_threshold: minimum mask response of a match; ``None``: 0.3 (binary edges) or 0.08 (grey).
        relative_threshold: with grey edges, the frame's threshold is at most this fraction of the median response
            of the coarse search's sites at its pose (the lines' own contrast in this frame), never under
            ``min_threshold``: blur flattens the ridges the 5 x 5 masks see (paper_walk's sites at the true pose:
            median 0.58 sharp, 0.084 at blur 2 px, 0.022 at 3 px, where 0.08 keeps none and the walk is lost).
            0: the fixed ``mask_threshold``.
        min_threshold: the floor of the relative threshold.
        mu: ViSP's contrast bounds ``(mu1, mu2)`` on the ratio of new to previous response.
    """

    range: int = 6
    choice: str = "strongest"
    mask_threshold: float | None = None
    relative_threshold: float = 0.35
    min_threshold: float = 0.004
    mu: tuple[float, float] = (0.5, 0.5)


@dataclass(frozen=True)
class SolveConfig:
    """The robust Gauss-Newton pose update and the prediction between frames (``tracker.solve``).

    Attributes:
        rounds: new-site rounds per frame.
        gn_iters: Gauss-Newton steps per round, matches held fixed.
        prior: ``constant_velocity`` or ``none`` (prediction between frames).
        hold_lost: under ``constant_velocity``, a segment flagged lost gives its own joint's entries no velocity for
            the next two frames (its estimate is no evidence of its motion; a lost frame's segments are all lost); a
            slipped one keeps its velocity (:mod:`~suittrack.track.prediction`).
        damping: Levenberg-Marquardt relative damping.
        ridge: absolute damping.
        robust: use Tukey weights (else least squares).
        prior_weight: pull of every joint angle towards its predicted value (px^2 per rad^2): it holds limbs that
            few sites see.
        max_step_rad: largest change of a joint angle per Gauss-Newton step.
        min_sigma_px: floor of the robust scale.
        segment_sites: with this many residuals or more, a segment's Tukey weights come from its own median and
            scale ``s`` (not its item's ``sigma``), times ``min(1, (sigma / s)^2)``: a segment whose residuals spread
            more than the rest weighs less (a model that departs from that segment's suit). 0: off (the item's).
    """

    rounds: int = 3
    gn_iters: int = 3
    prior: str = "constant_velocity"
    hold_lost: bool = True
    damping: float = 1e-3
    ridge: float = 1e-3
    robust: bool = True
    prior_weight: float = 200.0
    max_step_rad: float = 0.15
    min_sigma_px: float = 0.3
    segment_sites: int = 0


@dataclass(frozen=True)
class CoarseConfig:
    """The exhaustive search that corrects the prediction before the fine rounds (``tracker.coarse``).

    The root translation on a horizontal grid (+-``translation_m``, step ``translation_step_m``), then every other
    coordinate in chain order (+-``angle_deg``, step ``angle_step_deg``; the root rotation about the vertical included,
    and with ``tilt`` about the horizontal axes), each hypothesis scored by the summed grey ridge-mask response of the
    sites it moves, at their exact projections, in all views. A shift of one grid period fits one view but not the
    others, so the multi-view score tells the periods apart where a local search cannot.

    Attributes:
        enabled: run the coarse search.
        translation_m: half-width of the root translation's horizontal grid, metres.
        translation_step_m: its step, metres.
        translation_levels: the grid searched coarse to fine (:func:`~suittrack.track.coarse.translation_grids`):
            1 scores every step of the grid (169 hypotheses); ``L > 1`` scores the grid at ``2^(L-1)`` steps, then
            ``L - 1`` times the 3 x 3 around the winner at half the last spacing, ending on the same step (49 + 9 for
            ``L = 2``). Coarse to fine misses the true peak: the score's peak is about +-8 mm wide at two thirds
            of its height, so a 2 cm grid can sample it at two thirds while an alias one period away (a torso
            meridian, 52 mm) sits on a grid point (the 4x walk's last frame: 55 mm off and lost with 2 levels, 2 mm
            with 1); the translations are a small part of the search (no difference measured in frame time).
        angle_deg: half-range of the other coordinates' search, degrees.
        angle_step_deg: its step, degrees.
        tilt: after the yaw, the whole body also turned about the world's two horizontal axes through the root, over
            the same angles (the torso's pitch and roll: a kick leans the trunk back 10 degrees a frame past its
            velocity, and the fine rounds alone then settle the neck and the arms on neighbouring grid lines).
        site_stride: use every k-th site for the scores.
        vertical_m: before the horizontal grid, the root's height on a line from the last frame's height to the
            predicted one, +-this (steps of half ``translation_step_m``; 0: off). At twice the walking speed the
            pelvis's bob departs from a constant-velocity prediction by up to 52 mm at a heel strike, but never
            from the last height by more than ~20 mm. The margin stays under half the ring spacing: every view sees
            a vertical shift by one ring alike, so the score cannot tell.
        blur_px: blur of the grey image the scores are computed in: 3 px tolerates a model that departs from the
            suit (10 mm cross jitter and 3 % dimension error: MPJPE 17.5 mm, against 137 mm at 1 px) and costs
            nothing on the exact model (2.46 against 2.43 mm).
        fast_velocity_deg: a frame whose prediction moves some joint angle by more than this (degrees, the velocity of
            the last two frames; paper_walk: at most 10) is searched over ``fast_gain`` times that change (at least
            ``angle_deg``, at most ``fast_max_deg``; in 10 steps each way) and with ``start.vertical_m``: at three
            times the walking speed the angles depart from a constant velocity by up to 33 degrees a frame.
            0: off.
        fast_gain: that range over the largest predicted change.
        fast_max_deg: its largest half-range, degrees.
    """

    enabled: bool = True
    translation_m: float = 0.06
    translation_step_m: float = 0.01
    translation_levels: int = 1
    angle_deg: float = 12.0
    angle_step_deg: float = 2.0
    tilt: bool = False
    site_stride: int = 2
    vertical_m: float = 0.03
    blur_px: float = 3.0
    fast_velocity_deg: float = 14.0
    fast_gain: float = 1.2
    fast_max_deg: float = 45.0


@dataclass(frozen=True)
class OutlineConfig:
    """The segments' outlines (occluding contours), tracked with step masks on the grey image (``tracker.outlines``).

    They are not periodic, so their search may reach ``range`` pixels and tell one grid line from the next. Off by
    default: on the default renders (suit mean grey ~85 against a 115 background) the blurred outline is too weak
    and the matches scatter (measured: median |offset| 5.7 px from the predicted contour, which is within 0.4 px of
    the rendered silhouette).

    Attributes:
        enabled: track the outlines too.
        range: search half-range of an outline site, pixels.
        step_m: their spacing along the bone, metres.
        threshold: minimum |response| of a match.
        blur_px: blur of the grey image they are matched in (it averages the grid away).
        weight: their robust weights' factor in the solve, besides ``min(1, (sigma_edges / sigma_outlines)^2)``
            (each kind's own robust scale); the loss tests judge the grid sites alone.
    """

    enabled: bool = False
    range: int = 10
    step_m: float = 0.02
    threshold: float = 0.02
    blur_px: float = 4.0
    weight: float = 0.3


@dataclass(frozen=True)
class LossConfig:
    """When a frame, or a segment, is lost (``tracker.loss``).

    Attributes:
        good_fraction: a frame is lost when fewer of its sites than this fraction keep a good match.
        residual_px: ... or when its mean residual exceeds this.
        sigma_px: ... or when the robust scale (1.4826 MAD) of its normal residuals exceeds this: on an image of
            pure noise every site finds some "edge" and the weights keep most, but the residuals spread over the
            search range (paper_walk's frames of uniform noise: 2.62-3.23 px, residual 1.96-2.35 px, good fraction
            0.87). A tracked frame of the exact model sits at 0.3 px, the floor, but a model that departs from the
            suit spreads them at the true pose already (3 % dimensions and 10 mm cross jitter: 1.47-1.81 px there,
            1.07-1.62 px tracked: 3 of 30 frames lost, joints 4-10 mm off). A higher gate is no cure: a frame tracked
            78 mm off (``tests/test_sequence.py``'s frame after noise, one round without the coarse search) measures
            1.56 px, residual 1.14 px, good fraction 0.81, as the mismatched model's good frames do.
        segment_min_sites: a segment with fewer candidate sites is ``unseen`` (not judged); one with more is lost
            by the good-fraction and residual tests on its own sites.
        jump_ratio: ... or when its mean residual exceeds this many times the item's residual level (0: off), the
            running mean of the residuals of its frames not lost: a pose that locked onto the neighbouring grid
            lines keeps residuals far under ``residual_px`` but well above what the same images gave while it held
            (the punch's lost frames: 0.8-1.2 px against 0.07 before), and the level follows slow changes of the
            images (noise, blur, the model's mismatch) that raise the residual of every frame.
        jump_floor_px: ... and this: residuals under it are never a jump.
        level_rate: the level's update rate per frame not lost (an exponential moving average; the first frame
            sets it).
        min_seen_fraction: a frame is lost when fewer than this fraction of the segments are seen (have
            ``segment_min_sites`` candidates): the unseen limbs' pose is not measured (a run at the edge of ring5,
            where the shanks and arms leave the views, was 137-472 mm off with the torso's residuals at 0.1 px).
    """

    good_fraction: float = 0.4
    residual_px: float = 2.5
    sigma_px: float = 1.5
    segment_min_sites: int = 12
    jump_ratio: float = 3.0
    jump_floor_px: float = 0.3
    level_rate: float = 0.2
    min_seen_fraction: float = 0.4


@dataclass(frozen=True)
class CrossesConfig:
    """Joint tracking of crosses and edges (``tracker.crosses``, issue 15): the grid's crosses detected in every view's
    body region (:mod:`~suittrack.track.crosses`, on the thinned binary map the ``binary`` edge mode already computes),
    labelled at the pose after the coarse search (:mod:`~suittrack.track.cross_labels`: a ring offset per segment that
    does not repeat with the grid's period), and added as 2-D reprojection rows to every Gauss-Newton step of the
    rounds (:mod:`~suittrack.track.cross_rows`). Glue: :mod:`~suittrack.track.cross_step`.

    Attributes:
        enabled: track the crosses too, in every frame.
        on_doubt: where they are not enabled, a frame item that the edges alone leave lost, or with a segment lost
            (:meth:`~suittrack.track.types.FrameResult.doubtful`), is solved again from the coarse pose with them, and
            takes that solve where it holds better (:meth:`~suittrack.track.types.FrameResult.better_than`): a
            whole-body slip by one ring, which the edges fit with small residuals but the residual-jump test loses,
            is found and undone that frame; frames that hold cost nothing more.
        rounds: the last this many of the frame's ``solve.rounds`` carry the cross rows (0: all); the rounds before
            them run without, in the one compiled call where it applies; those with run step by step in torch.
        correct_offsets: an item with a segment whose labels say it is a ring off (a confident offset) is moved back
            before the rounds: from the prediction, by ``correct_iters`` Gauss-Newton steps on the crosses alone, the
            coarse search again, and as many steps on the crosses labelled there, so the edges are searched from the
            right period (:func:`~suittrack.track.cross_step.frame_crosses`).
        correct_iters: those steps, each time.
        min_support: an offset is confident with at least this many crosses preferring it ...
        min_margin: ... and a score margin over the next best offset of at least this (label units); the crosses of a
            segment with a nonzero offset that is not confident are not used in that frame.
        keep_margin: nor those of a segment whose best offset (zero included) beats the next best by less than this:
            a tie says the prediction may be a ring off (offset 0 alone wins by ``prior_cost`` 1.5 without evidence).
        max_offset: ring offsets searched per segment, ``[-max_offset, max_offset]``.
        sigma_cross_px: position noise of a four-armed cross per pixel axis: its rows weigh
            ``(sigma_edge / sigma_cross_px)^2`` against an edge row.
        sigma_tee_px: the same for a T-junction.
        reject_px: a cross whose reprojection residual reaches this gets weight 0 (Tukey).
    """

    enabled: bool = False
    on_doubt: bool = True
    rounds: int = 1
    correct_offsets: bool = True
    correct_iters: int = 4
    min_support: int = 5
    min_margin: float = 2.0
    keep_margin: float = 1.0
    max_offset: int = 1
    sigma_cross_px: float = 0.1
    sigma_tee_px: float = 0.35
    reject_px: float = 40.0


@dataclass(frozen=True)
class StartConfig:
    """The first frames of a sequence, whose velocity is not known yet (``tracker.start``, issue 15 item 5).

    A sequence started from one pose (``init=gt``, ``init=npz`` with one frame, ``init=auto``, or a recovered frame)
    has no velocity: the first frame's prediction is the start pose, the second's the first frame's pose with the
    velocity of the first frame's refinement (about zero). The first ``frames`` frames after
    :meth:`~suittrack.track.tracker.Tracker.init_state` run the coarse search with these wider ranges (and their edge
    maps with a margin wide enough for them), so a person who moves a ring or more a frame is found at frame 1, and
    from frame 2 on the velocity is that of two solved frames.

    Attributes:
        frames: frames searched wide after a start (0: off).
        translation_m: half-width of the root translation's horizontal grid, metres (``coarse.translation_m``).
        angle_deg: half-range of the other coordinates, degrees; angle_step_deg: its step.
        vertical_m: the root height's margin (``coarse.vertical_m``).
        tilt: the whole body's tilts searched too (``coarse.tilt``).
        roi_margin_px: margin of the edge-map region (``edges.roi_margin_px``).
        prior_weight: the pull towards the prediction (``solve.prior_weight``): a prediction without velocity is
            no better than the search's start.
        passes: coarse search and rounds per frame, each from the last one's pose.
        position: before each pass's coarse search, search the root's position on one 3-D grid (height and
            horizontal position together, :mod:`~suittrack.track.position_search`): +-``translation_m`` every
            ``position_step_m`` horizontally, +-``vertical_m`` every ``height_step_m`` in height. The coarse search
            settles the height first, at the predicted horizontal position: a prediction 5 cm off horizontally gives
            a height a centimetre off and then the wrong grid period (a run at 60 fps from its true first pose: 24 mm
            at frame 1 without, 0.7 mm with).
        position_step_m: the joint grid's horizontal step, metres; height_step_m: its vertical step.
        on_loss: a frame item that the tracker loses after the start is searched again as at a start (these
            ranges, the maps' margin, the position grid, ``passes``) from its prediction (``"predicted"``), from the
            last pose (``"last"``: no velocity) or from both in turn (``"both"``), and takes each solve where it holds
            better than the best so far (:meth:`~suittrack.track.types.FrameResult.better_than`); ``"off"``: not.
            A frame that holds costs nothing more; a lost one two more solves with ``"both"``.
    """

    frames: int = 2
    translation_m: float = 0.16
    angle_deg: float = 30.0
    angle_step_deg: float = 3.0
    vertical_m: float = 0.05
    tilt: bool = True
    roi_margin_px: int = 48
    prior_weight: float = 5.0
    passes: int = 2
    position: bool = True
    position_step_m: float = 0.02
    height_step_m: float = 0.01
    on_loss: str = "both"


@dataclass(frozen=True)
class RefindConfig:
    """A lost limb re-found on its own (``tracker.refind``, issue 15 item 3; the sequence loop's
    :func:`~suittrack.sequence.track_sequence` runs it, :mod:`~suittrack.initialize.refind` has the method): where a
    segment is lost while the frame holds, the angles that move only its subtree are searched on grids from the frame's
    images (the visual hull ranks them, the tracker refines the best, the detected crosses decide), the rest of the pose
    kept, and the frame takes the result where it explains more crosses and the subtree is no longer lost. Frames
    without a lost segment cost nothing.

    Attributes:
        enabled: re-find lost limbs.
        grid_deg: spacing of the subtree's angle grids, degrees.
        hypotheses: the best hull fits of each grid refined by the tracker (at least 10 cm apart).
        max_calls: most re-finds in one sequence.
        twist_aliases: search from the lost limb's parent spun by one grid period too (a thigh's or upper arm's
            grid repeats with its meridians, :mod:`suittrack.body.symmetry`), the parent's twist re-found with it.
        parents: where nothing better is found for a lost limb, search again with its parent (an upper arm with a
            lost forearm, a thigh with a lost shank: the parent may sit wrong on a neighbouring grid line unflagged).
    """

    enabled: bool = True
    grid_deg: float = 20.0
    hypotheses: int = 4
    max_calls: int = 50
    twist_aliases: bool = True
    parents: bool = True


@dataclass(frozen=True)
class RefitConfig:
    """The suit's dimensions re-estimated online from the edges (``tracker.refit``, :mod:`~suittrack.track.refit`):
    per segment a length scale (the rings' heights and the shape along the bone, from the segment's joint) and a radius
    scale, fitted by least squares to the normal residuals of every tracked frame's sites at its solved pose, the
    model's own dimensions a prior; the tracker's model is rebuilt with them every ``every`` frames where some scale
    moved by ``min_change``. Off by default.

    Attributes:
        enabled: re-estimate the dimensions.
        radial: the radii too (else the lengths only).
        every: frames between two rebuilds of the model.
        prior: information of the model's own dimensions, px^2 per (scale)^2: a segment whose sites give less stays
            near its model.
        max_change: a scale stays within ``1 +- max_change``.
        min_change: a rebuild where some scale moved by at least this since the last.
    """

    enabled: bool = False
    radial: bool = True
    every: int = 5
    prior: float = 20000.0
    max_change: float = 0.1
    min_change: float = 0.003
