"""The articulated moving-edge tracker (paper sections 3 and 4).

Per frame and batch item: predict the pose (constant velocity by default), then ``rounds`` times:

1. sample the model's wireframe curves at the current pose, every ``site_step_px`` pixels in every view,
   keeping the sites that face the camera and that no segment hides (analytic, ``body/visibility.py``), whose
   neighbouring grid lines are far enough on screen, and that lie away from crosses (and from a box's vertical
   edges, where a line bends);
2. search each site's edge along its image normal in the new frame's edge map with the oriented mask of its
   direction (eq. 1, ``edges/moving_edges.py``); the search range of a site is at most ``search_range`` and less
   than half the projected spacing of the grid there, so the search cannot reach the neighbouring line;
3. hold the matches fixed and take ``gn_iters`` robust Gauss-Newton / Levenberg-Marquardt steps on the normal
   residuals of all views stacked (eq. 3 through the chain, eq. 4), with Tukey weights and joint limits.

A frame is *lost* when the fraction of good sites (matched and not rejected by the robust weights) is below
``lost_good_fraction``, the mean inlier residual exceeds ``lost_residual_px`` or the robust scale of the residuals
exceeds ``lost_sigma_px``. Items of the batch are
independent; the device follows the inputs.

Views that are not usable in a frame (a missing or corrupt image, ``valid`` false in :meth:`Tracker.step`) give no
sites: their edge maps are not computed, and neither the coarse search nor Gauss-Newton sees them. An item with no
usable view keeps the predicted pose and is lost.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
import torch
from tqdm import tqdm

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import point_jacobian, transform_local_points
from suittrack.body.visibility import ShapeTable, ray_hits, site_visibility
from suittrack.edges.kernels import orientation_index, ridge_kernel_bank, step_kernel_bank
from suittrack.edges.moving_edges import PaddedMaps, mask_responses, search_along_normals
from suittrack.edges.preprocess import body_rois, edge_maps
from suittrack.errors import SuitTrackError
from suittrack.eval.metrics import STATUS_LOST, STATUS_OK
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import make_transform, rotvec_to_rotmat, se3_log
from suittrack.solve.irls import damped_step, tukey_weights

__all__ = ["TrackerConfig", "Tracker", "TrackState", "TrackResult", "STATUS_OK", "STATUS_LOST"]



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
            frame: 0.3 px, the floor).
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
        if out.search_range < 1 or out.orientations < 1 or out.rounds < 1 or out.gn_iters < 1:
            raise SuitTrackError("tracker: search_range, orientations, rounds and gn_iters must be >= 1")
        return out


@dataclass
class TrackState:
    """What the tracker carries from frame to frame.

    Attributes:
        pose: ``(B, D)`` last estimate; previous: ``(B, D)`` the one before (for the motion prior) or None.
        maps: padded edge maps of the last frame (``None`` before the first frame).
    """

    pose: torch.Tensor
    previous: torch.Tensor | None = None
    maps: PaddedMaps | None = None


@dataclass
class TrackResult:
    """A tracked sequence.

    Attributes:
        pose: ``(B, T, D)``; status: ``(B, T)`` int (0 ok, 1 lost); residual: ``(B, T)`` mean inlier |normal
        residual| in pixels; good_fraction: ``(B, T)``; sites: ``(B, T)`` sites used; seconds: ``(T,)`` time
        per frame (edge maps included).
    """

    pose: torch.Tensor
    status: torch.Tensor
    residual: torch.Tensor
    good_fraction: torch.Tensor
    sites: torch.Tensor
    seconds: torch.Tensor = field(default_factory=lambda: torch.zeros(0))


class Tracker:
    """Tracks a body model in multi-view images.

    Args:
        model: the body (skeleton + suit grid).
        cameras: the rig (shared by all batch items).
        cfg: :class:`TrackerConfig` or a mapping of its fields.
    """

    def __init__(self, model: BodyModel, cameras: Cameras, cfg: TrackerConfig | Mapping[str, Any] | None = None) -> None:
        self.model = model
        self.cfg = cfg if isinstance(cfg, TrackerConfig) else TrackerConfig.from_dict(cfg)
        self.cameras = cameras
        if len({tuple(s) for s in cameras.sizes.tolist()}) != 1:
            raise SuitTrackError("tracker: all cameras must share one image size")
        self.width, self.height = (int(v) for v in cameras.sizes[0].tolist())
        c = self.cfg
        self.mask_threshold = c.mask_threshold if c.mask_threshold is not None else (0.3 if c.edge_mode == "binary" else 0.08)
        boxes = [s.name for s in model.suit.segments if s.shape.kind != "cylinder"]
        if c.outlines and boxes:
            raise SuitTrackError(f"tracker.outlines: outline sites are implemented for cylinder segments only; the body has "
                                 f"box segment(s) {boxes} (set tracker.outlines=false)")
        self._build_sites()
        self._device_cache: dict[tuple, dict[str, Any]] = {}

    # ------------------------------------------------------------------ model sites
    def _build_sites(self) -> None:
        """Fine samples of every curve, their neighbour-line points (for the on-screen spacing) and curve ids."""
        c = self.cfg
        suit = self.model.suit
        cv = suit.curves(c.curve_step_m)
        keep = np.ones(len(cv["local"]), bool)
        nb = np.zeros((len(cv["local"]), 2, 3))
        for i, seg in enumerate(suit.segments):
            sel = np.flatnonzero(cv["segment"] == i)
            h, phi, line, ring_site = cv["local"][sel, 2], cv["phi"][sel], cv["line"][sel], cv["kind"][sel] == 0
            rings, mers = seg.grid.rings, seg.grid.meridians
            # away from crosses: the other line of a cross lies along the search direction
            _, _, t_phi, t_h = seg.shape.surface(h, phi)
            d_ring = np.abs(h[:, None] - rings[None]).min(1) * np.linalg.norm(t_h, axis=1)
            d_mer = np.abs(np.angle(np.exp(1j * (phi[:, None] - mers[None])))).min(1) * np.linalg.norm(t_phi, axis=1)
            keep[sel[np.where(ring_site, d_mer, d_ring) < c.cross_margin * seg.grid.line_width]] = False
            # away from a box's vertical edges: the projected line bends there (inf on a cylinder)
            keep[sel[seg.shape.crease_distance(h, phi) < c.crease_margin * seg.grid.line_width]] = False
            # neighbour lines: a ring's are the adjacent rings at the same angle, a meridian's the adjacent
            # meridians at the same height (a missing neighbour at the grid's end repeats the other one)
            lo_r = rings[np.clip(line - 1, 0, len(rings) - 1)]
            hi_r = rings[np.clip(line + 1, 0, len(rings) - 1)]
            lo_r = np.where(line - 1 < 0, hi_r, lo_r)
            hi_r = np.where(line + 1 >= len(rings), lo_r, hi_r)
            lo_m = mers[(line - 1) % len(mers)] - np.where(line - 1 < 0, 2 * np.pi, 0)
            hi_m = mers[(line + 1) % len(mers)] + np.where(line + 1 >= len(mers), 2 * np.pi, 0)
            for k, (ring_h, mer_phi) in enumerate(((lo_r, lo_m), (hi_r, hi_m))):
                nb[sel, k] = seg.shape.surface(np.where(ring_site, ring_h, h), np.where(ring_site, phi, mer_phi))[0]
        curve_id = cv["segment"] * 100000 + cv["kind"] * 10000 + cv["line"]
        self._sites = {k: v[keep] for k, v in cv.items()}
        self._sites["neighbours"] = nb[keep]
        _, first = np.unique(curve_id[keep], return_index=True)
        start = np.zeros(keep.sum(), bool)
        start[first] = True
        self._sites["curve_start"] = start
        # outline samples: heights along every segment (the contour angles depend on the camera, per frame)
        hs, segs, rads = [], [], []
        for i, seg in enumerate(suit.segments):
            lo, hi = seg.grid.rings[0], seg.grid.rings[-1]
            h = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / c.outline_step_m)) + 1))
            hs.append(h)
            segs.append(np.full(len(h), i))
            rads.append(np.stack(seg.shape.radii(h), axis=-1))
        h, seg_o, rad = np.concatenate(hs), np.concatenate(segs), np.concatenate(rads)
        self._outline = {"h": h, "segment": seg_o, "radii": rad}

    def _tensors(self, dtype: torch.dtype, device: torch.device) -> dict[str, Any]:
        key = (dtype, str(device))
        if key not in self._device_cache:
            t = lambda a, dt=dtype: torch.as_tensor(np.asarray(a), dtype=dt, device=device)  # noqa: E731
            s = self._sites
            self._device_cache[key] = {
                "local": t(s["local"]), "normal": t(s["normal"]), "tangent": t(s["tangent"]),
                "neighbours": t(s["neighbours"]), "segment": t(s["segment"], torch.long),
                "curve_start": t(s["curve_start"], torch.bool),
                "dof_mask": self.model.skeleton.dof_mask(device),
                "bank": ridge_kernel_bank(self.cfg.orientations, self.cfg.mask_size, self.cfg.edge_mode,
                                          self.cfg.line_width_px, dtype=torch.float32, device=device),
                "cams": self.cameras.to(device=device, dtype=dtype),
                "shapes": ShapeTable.from_suit(self.model.suit, dtype=dtype, device=device),
                "grey_bank": ridge_kernel_bank(self.cfg.orientations, self.cfg.mask_size, "grey", self.cfg.line_width_px,
                                               dtype=torch.float32, device=device),
                "step_bank": step_kernel_bank(self.cfg.orientations, self.cfg.mask_size, dtype=torch.float32, device=device),
                "o_h": t(self._outline["h"]), "o_segment": t(self._outline["segment"], torch.long),
                "o_radii": t(self._outline["radii"]),
            }
        return self._device_cache[key]

    # ------------------------------------------------------------------ public API
    def init_state(self, init_pose: torch.Tensor) -> TrackState:
        """Start a sequence at ``init_pose (B, D)`` (the pose of frame 0, refined on it by the first step)."""
        if init_pose.ndim != 2:
            raise SuitTrackError(f"init pose: expected shape (B, {self.model.num_dofs}), got {tuple(init_pose.shape)}")
        self.model.skeleton.check_pose(init_pose, "init pose")
        return TrackState(pose=init_pose.clone())

    def track(self, images: torch.Tensor | np.ndarray, init_pose: torch.Tensor, progress: bool = False,
              valid: torch.Tensor | np.ndarray | None = None) -> TrackResult:
        """Track whole sequences.

        Args:
            images: ``(B, T, V, H, W)`` uint8 grey frames.
            init_pose: ``(B, D)`` pose of frame 0; its dtype and device are the tracker's for this call.
            progress: show a tqdm bar.
            valid: ``(B, T, V)`` bool, the usable views of every frame (see :meth:`step`); ``None``: all.

        Returns:
            :class:`TrackResult` with ``pose (B, T, D)``.
        """
        images = torch.as_tensor(images)
        if images.ndim != 5:
            raise SuitTrackError(f"images: expected shape (B, T, V, H, W), got {tuple(images.shape)}")
        if valid is not None:
            valid = torch.as_tensor(valid)
            if valid.shape != images.shape[:3]:
                raise SuitTrackError(f"valid: expected shape {tuple(images.shape[:3])} (B, T, V), got {tuple(valid.shape)}")
        state = self.init_state(init_pose)
        out = []
        for t in tqdm(range(images.shape[1]), desc="tracking", unit="frame", disable=not progress, leave=False):
            out.append(self.step(state, images[:, t], None if valid is None else valid[:, t]))
        return TrackResult(
            pose=torch.stack([o["pose"] for o in out], 1), status=torch.stack([o["status"] for o in out], 1),
            residual=torch.stack([o["residual"] for o in out], 1), good_fraction=torch.stack([o["good_fraction"] for o in out], 1),
            sites=torch.stack([o["sites"] for o in out], 1), seconds=torch.tensor([o["seconds"] for o in out]))

    def step(self, state: TrackState, images: torch.Tensor | np.ndarray,
             valid: torch.Tensor | np.ndarray | None = None) -> dict[str, torch.Tensor]:
        """Track one frame and advance ``state``.

        Args:
            state: from :meth:`init_state` (updated in place).
            images: ``(B, V, H, W)`` uint8 frame of every view.
            valid: ``(B, V)`` bool, the usable views (a missing or corrupt image is false: its pixels are ignored,
                it gives no sites); ``None``: all views. An item without a usable view keeps the predicted pose and
                is lost. With every view usable the result is the same as with ``None``.

        Returns:
            ``pose (B, D)``, ``status (B,)``, ``residual (B,)``, ``good_fraction (B,)``, ``sites (B,)``, ``views (B,)``
            (usable views) and ``seconds`` (float, this frame's time).
        """
        t0 = time.perf_counter()
        c = self.cfg
        images = torch.as_tensor(images)
        B, V = state.pose.shape[0], len(self.cameras)
        if images.shape != (B, V, self.height, self.width):
            raise SuitTrackError(f"images: expected shape ({B}, {V}, {self.height}, {self.width}), got {tuple(images.shape)}")
        dtype, device = state.pose.dtype, state.pose.device
        if valid is not None:
            valid = torch.as_tensor(valid)
            if valid.shape != (B, V) or valid.dtype != torch.bool:
                raise SuitTrackError(f"valid: expected a ({B}, {V}) bool mask of the usable views, got "
                                     f"{tuple(valid.shape)} {valid.dtype}")
            valid = valid.to(device)
        tens = self._tensors(dtype, device)
        sk = self.model.skeleton
        pose = state.pose
        if c.prior == "constant_velocity" and state.previous is not None:
            delta = _pose_difference(sk, state.previous, state.pose)
            pose = sk.apply_update(state.pose, delta)

        predicted = pose
        # edge maps in the region of the projected body (predicted pose)
        X = transform_local_points(sk.segment_transforms(pose), tens["segment"], tens["local"])
        pix, depth = tens["cams"].project(X)
        rois = body_rois(pix, depth > 0, self.cameras.sizes, c.roi_margin_px + max(c.search_range, c.outline_range)).cpu().numpy()
        if valid is not None:
            rois[~valid.cpu().numpy()] = 0  # empty boxes: no edge map for an unusable view
        frame_np = images.cpu().numpy()
        pad = c.mask_size // 2 + 2
        maps = PaddedMaps.from_maps(torch.from_numpy(edge_maps(frame_np, rois, c.edge_mode, c.threshold)).to(device), pad)
        grey = PaddedMaps.from_maps(torch.from_numpy(edge_maps(frame_np, rois, "grey", blur_px=c.outline_blur_px)).to(device), pad) \
            if c.outlines else None

        if c.coarse_search:
            score_maps = PaddedMaps.from_maps(
                torch.from_numpy(edge_maps(frame_np, rois, "grey", blur_px=c.coarse_blur_px)).to(device), pad)
            pose = self._coarse_search(pose, score_maps, tens, B, V, valid,
                                       state.pose[:, 2] if state.previous is not None else None)

        prev_frames = sk.segment_transforms(state.pose) if state.maps is not None else None
        stats = None
        for _ in range(c.rounds):
            matched = []
            sites = self._select_sites(pose, tens, B, V, valid)
            if sites is not None:
                prev_resp = None
                if state.maps is not None:  # zeta_prev: the site's response in the previous frame at the previous pose
                    prev_resp = self._responses(state.maps, prev_frames, sites, tens)
                res = search_along_normals(maps, sites["image"], sites["pix"], sites["normal"], sites["kernel"],
                                           sites["range"], c.search_range, prev_resp, self.mask_threshold, c.mu,
                                           nearest=c.site_choice == "nearest")
                matched.append((sites, res))
            if c.outlines:
                outline = self._select_outline_sites(pose, tens, B, V, valid)
                if outline is not None:
                    res = search_along_normals(grey, outline["image"], outline["pix"], outline["normal"], outline["kernel"],
                                               outline["range"], c.outline_range, None, c.outline_threshold, c.mu, absolute=True,
                                               nearest=True)
                    matched.append((outline, res))
            if not matched:
                break
            candidates = sum(torch.bincount(m[0]["b"], minlength=B) for m in matched).to(dtype)
            keep = [(m, r.valid) for m, r in matched]
            sub = {k: torch.cat([m[k][v] for m, v in keep]) for k in ("b", "v", "image", "pix", "normal", "local", "seg")}
            if len(sub["b"]) == 0:
                break
            offset = torch.cat([r.offset[r.valid] for _, r in matched]).to(dtype)
            target = sub["pix"] + offset[:, None] * sub["normal"]
            pose, stats = self._gauss_newton(pose, sub, target, tens, B, predicted)
            stats["candidates"] = candidates
        if stats is None:
            zeros = torch.zeros(B, dtype=dtype, device=device)
            stats = {"good": zeros, "candidates": zeros, "residual": torch.full_like(zeros, torch.inf),
                     "sigma": torch.full_like(zeros, torch.inf)}
        good_fraction = stats["good"] / stats["candidates"].clamp(min=1)
        lost = ((good_fraction < c.lost_good_fraction) | (stats["residual"] > c.lost_residual_px)
                | (stats["sigma"].to(dtype) > c.lost_sigma_px))
        views = torch.full((B,), V, dtype=torch.int64, device=device) if valid is None else valid.sum(1)
        if valid is not None:  # nothing seen: keep the prediction
            pose = torch.where((views > 0)[:, None], pose, predicted)
            lost = lost | (views == 0)
        state.previous, state.pose, state.maps = state.pose, pose, maps
        return {"pose": pose, "status": torch.where(lost, STATUS_LOST, STATUS_OK).to(torch.int64),
                "residual": stats["residual"], "good_fraction": good_fraction, "sites": stats["candidates"],
                "views": views, "seconds": time.perf_counter() - t0}

    # ------------------------------------------------------------------ internals
    def _select_sites(self, pose: torch.Tensor, tens: dict[str, Any], B: int, V: int,
                      valid: torch.Tensor | None = None) -> dict[str, torch.Tensor] | None:
        """Visible, well-separated sites at ``pose`` in the usable views (``valid (B, V)``, None: all), flattened over
        (item, view, sample)."""
        c = self.cfg
        sk = self.model.skeleton
        cams: Cameras = tens["cams"]
        frames = sk.segment_transforms(pose)  # (B, S, 4, 4)
        seg = tens["segment"]
        rot = frames[:, seg, :3, :3]  # (B, N, 3, 3)
        X = (rot @ tens["local"][..., None])[..., 0] + frames[:, seg, :3, 3]
        normal_w = (rot @ tens["normal"][..., None])[..., 0]
        tangent_w = (rot @ tens["tangent"][..., None])[..., 0]
        visible = site_visibility(tens["shapes"], frames, X, normal_w, seg, cams.centers, min_cos=c.min_cos)  # (B, V, N)
        pix, depth, J = cams.project_with_jacobian(X)  # (B, V, N, 2), (B, V, N), (B, V, N, 2, 3)
        tan_img = (J @ tangent_w[:, None, :, :, None])[..., 0]  # (B, V, N, 2)
        tan_len = tan_img.norm(dim=-1).clamp(min=1e-9)
        normal_img = torch.stack([-tan_img[..., 1], tan_img[..., 0]], dim=-1) / tan_len[..., None]
        # one site every site_step_px along each projected curve
        step = (pix[..., 1:, :] - pix[..., :-1, :]).norm(dim=-1)
        step = torch.cat([torch.zeros_like(step[..., :1]), step], dim=-1)
        step = torch.where(tens["curve_start"], torch.zeros_like(step), step)
        cum = torch.cumsum(step, dim=-1)
        curve_index = torch.cumsum(tens["curve_start"].long(), 0) - 1
        offset = cum.gather(-1, torch.nonzero(tens["curve_start"])[:, 0].expand(*cum.shape[:-1], -1))
        cum = cum - offset[..., curve_index]
        bucket = torch.floor(cum / c.site_step_px)
        prev_bucket = torch.cat([torch.full_like(bucket[..., :1], -1), bucket[..., :-1]], dim=-1)
        pick = tens["curve_start"] | (bucket != prev_bucket)
        # on-screen spacing of the neighbouring lines along the normal
        nbw = (rot[:, :, None] @ tens["neighbours"][..., None])[..., 0] + frames[:, seg, None, :3, 3]  # (B, N, 2, 3)
        nb_pix, _ = cams.project(nbw.reshape(B, -1, 3))
        nb_pix = nb_pix.reshape(B, V, -1, 2, 2)
        spacing = ((nb_pix - pix[..., None, :]) * normal_img[..., None, :]).sum(-1).abs().amin(-1)  # (B, V, N)
        rng = torch.clamp(torch.floor(c.spacing_fraction * spacing), max=c.search_range).long()
        margin = c.search_range + c.mask_size
        inside = ((pix[..., 0] > margin) & (pix[..., 0] < self.width - 1 - margin)
                  & (pix[..., 1] > margin) & (pix[..., 1] < self.height - 1 - margin))
        ok = visible & pick & inside & (depth > 0) & (spacing >= c.min_spacing_px) & (rng >= 1)
        if valid is not None:
            ok = ok & valid[:, :, None]
        idx = torch.nonzero(ok)
        if len(idx) == 0:
            return None
        b, v, n = idx.unbind(1)
        kernel_idx = orientation_index(tan_img[b, v, n], c.orientations)
        return {"b": b, "v": v, "image": b * V + v, "pix": pix[b, v, n], "normal": normal_img[b, v, n],
                "kernel": tens["bank"][kernel_idx], "range": rng[b, v, n], "local": tens["local"][n], "seg": seg[n]}

    def _select_outline_sites(self, pose: torch.Tensor, tens: dict[str, Any], B: int, V: int,
                              valid: torch.Tensor | None = None) -> dict[str, torch.Tensor] | None:
        """Points of the segments' occluding contours seen by each usable camera (``valid (B, V)``, None: all),
        flattened over (item, view, sample).

        On the surface ``(rx(h) cos phi, ry(h) sin phi, h)`` the contour seen from a centre ``C`` (local
        coordinates) solves ``n(h, phi) . (C - X(h, phi)) = 0``; the untapered solution
        ``A cos phi + B sin phi = rx ry`` (``A = ry Cx``, ``B = rx Cy``) starts two Newton steps that add the taper.
        """
        c = self.cfg
        sk = self.model.skeleton
        cams: Cameras = tens["cams"]
        frames = sk.segment_transforms(pose)  # (B, S, 4, 4)
        seg, h = tens["o_segment"], tens["o_h"]
        rx, ry, drx, dry = tens["o_radii"].unbind(-1)
        F = frames[:, seg]  # (B, K, 4, 4)
        R, t = F[..., :3, :3], F[..., :3, 3]
        C = cams.centers.to(pose.dtype)  # (V, 3)
        Cl = ((C[None, :, None, :] - t[:, None]) [..., None, :] @ R[:, None]).squeeze(-2)  # (B, V, K, 3) = R^T (C - t)
        Cx, Cy, Cz = Cl.unbind(-1)
        A, Bc = ry * Cx, rx * Cy
        rho = torch.sqrt(A * A + Bc * Bc)
        seen = rho > rx * ry * 1.0001  # the camera is outside the segment's cylinder
        base = torch.atan2(Bc, A)
        half = torch.acos((rx * ry / rho.clamp(min=1e-9)).clamp(-1, 1))
        phis = torch.stack([base + half, base - half], dim=-1)  # (B, V, K, 2)

        def f(phi):
            cs, sn = torch.cos(phi), torch.sin(phi)
            e = lambda x: x[..., None]  # noqa: E731
            return (e(ry) * cs * (e(Cx) - e(rx) * cs) + e(rx) * sn * (e(Cy) - e(ry) * sn)
                    - (e(rx) * e(dry) * sn * sn + e(ry) * e(drx) * cs * cs) * (e(Cz) - e(h)))

        for _ in range(2):
            d = 1e-4
            slope = (f(phis + d) - f(phis - d)) / (2 * d)
            phis = phis - f(phis) / torch.where(slope.abs() > 1e-12, slope, torch.ones_like(slope))
        cs, sn = torch.cos(phis), torch.sin(phis)
        local = torch.stack([rx[..., None] * cs, ry[..., None] * sn, h[:, None].expand_as(cs)], dim=-1)  # (B, V, K, 2, 3)
        along = torch.stack([drx[..., None] * cs, dry[..., None] * sn, torch.ones_like(cs)], dim=-1)
        Xw = (R[:, None, :, None] @ local[..., None])[..., 0] + t[:, None, :, None]  # (B, V, K, 2, 3)
        Aw = (R[:, None, :, None] @ along[..., None])[..., 0]
        K = h.shape[0]
        Xf = Xw.reshape(B, V, K * 2, 3)
        view = torch.arange(V, device=pose.device)[None, :, None].expand(B, V, K * 2)
        pix, depth, J = cams.project_sites(Xf.reshape(-1, 3), view.reshape(-1))
        tan = (J @ Aw.reshape(-1, 3, 1))[..., 0]
        tan_len = tan.norm(dim=-1).clamp(min=1e-9)
        normal = torch.stack([-tan[:, 1], tan[:, 0]], dim=-1) / tan_len[:, None]
        ray = Xf - C[None, :, None, :]
        length = ray.norm(dim=-1)
        hidden = ray_hits(tens["shapes"], frames, C[None, :, None, :].expand_as(ray).reshape(B, -1, 3), ray.reshape(B, -1, 3),
                          (1.0 - 0.01 / length.clamp(min=1e-6)).reshape(B, -1)).reshape(B, V, K * 2)
        margin = c.outline_range + c.mask_size
        pix = pix.reshape(B, V, K * 2, 2)
        inside = ((pix[..., 0] > margin) & (pix[..., 0] < self.width - 1 - margin)
                  & (pix[..., 1] > margin) & (pix[..., 1] < self.height - 1 - margin))
        ok = seen.repeat_interleave(2, dim=-1) & ~hidden & inside & (depth.reshape(B, V, K * 2) > 0) & (tan_len.reshape(B, V, K * 2) > 1e-3)
        if valid is not None:
            ok = ok & valid[:, :, None]
        idx = torch.nonzero(ok)
        if len(idx) == 0:
            return None
        b, v, n = idx.unbind(1)
        flat = (b * V + v) * (K * 2) + n
        tan_sel = tan[flat]
        return {"b": b, "v": v, "image": b * V + v, "pix": pix[b, v, n], "normal": normal[flat],
                "kernel": tens["step_bank"][orientation_index(tan_sel, c.orientations)],
                "range": torch.full_like(b, c.outline_range), "local": local.reshape(B, V, K * 2, 3)[b, v, n],
                "seg": seg.repeat_interleave(2)[n]}

    def _coarse_search(self, pose: torch.Tensor, maps: PaddedMaps, tens: dict[str, Any], B: int, V: int,
                       valid: torch.Tensor | None = None, last_height: torch.Tensor | None = None) -> torch.Tensor:
        """Exhaustive multi-view template search around the prediction (``coarse_search`` in the config), scored in
        the usable views (``valid (B, V)``, None: all); ``last_height (B,)``: the root's height in the last frame."""
        c = self.cfg
        sk = self.model.skeleton
        sites = self._select_sites(pose, tens, B, V, valid)
        if sites is None:
            return pose
        stride = max(1, c.coarse_site_stride)
        sites = {k: v[::stride] for k, v in sites.items()}
        grey_bank = tens["grey_bank"]
        kernels = grey_bank[orientation_index(torch.stack([sites["normal"][:, 1], -sites["normal"][:, 0]], -1), c.orientations)]
        dof_mask = tens["dof_mask"][sites["seg"]]  # (M, D)

        def best_of(hyps: torch.Tensor, moved: torch.Tensor) -> torch.Tensor:
            """hyps (B, H, D) poses; moved (M,) bool sites scored. Returns the best pose per item (B, D)."""
            H = hyps.shape[1]
            frames = sk.segment_transforms(hyps)  # (B, H, S, 4, 4)
            sel = torch.nonzero(moved)[:, 0]
            if len(sel) == 0:
                return hyps[:, H // 2]
            b, seg, v = sites["b"][sel], sites["seg"][sel], sites["v"][sel]
            F = frames[b, :, seg]  # (m, H, 4, 4)
            X = (F[..., :3, :3] @ sites["local"][sel][:, None, :, None])[..., 0] + F[..., :3, 3]
            pix, _, _ = tens["cams"].project_sites(X.reshape(-1, 3), v.repeat_interleave(H))
            resp, inside = mask_responses(maps, sites["image"][sel].repeat_interleave(H), pix[:, None, :],
                                          kernels[sel].repeat_interleave(H, 0))
            resp = torch.where(inside[:, 0], resp[:, 0], torch.zeros_like(resp[:, 0])).reshape(-1, H)
            score = torch.zeros(B, H, dtype=resp.dtype, device=resp.device).index_add_(0, b, resp)
            scored = torch.zeros(B, dtype=torch.bool, device=b.device).index_fill_(0, b, True)
            best = torch.where(scored, score.argmax(dim=1), H // 2)  # an item without a scored site keeps its pose
            return hyps[torch.arange(B, device=hyps.device), best]

        D = sk.num_dofs
        if sk.root_dof == 6 and c.coarse_vertical_m > 0:
            # the root's height first, between the last frame's and the predicted one, +- coarse_vertical_m
            last = pose[:, 2] if last_height is None else last_height
            lo = torch.minimum(pose[:, 2], last) - c.coarse_vertical_m
            hi = torch.maximum(pose[:, 2], last) + c.coarse_vertical_m
            n = max(2, int(math.ceil(float((hi - lo).max()) / (c.coarse_translation_step_m / 2))) + 1)
            u = torch.linspace(0, 1, n, dtype=pose.dtype, device=pose.device)
            hyps = pose[:, None].repeat(1, n, 1)
            hyps[..., 2] = lo[:, None] + (hi - lo)[:, None] * u
            pose = best_of(hyps, torch.ones(len(sites["b"]), dtype=torch.bool, device=pose.device))
        if sk.root_dof == 6:
            r, st = c.coarse_translation_m, c.coarse_translation_step_m
            steps = torch.arange(-r, r + 1e-9, st, dtype=pose.dtype, device=pose.device)
            dx, dy = torch.meshgrid(steps, steps, indexing="ij")
            hyps = pose[:, None].repeat(1, dx.numel(), 1)
            hyps[..., 0] += dx.reshape(-1)
            hyps[..., 1] += dy.reshape(-1)
            pose = best_of(hyps, torch.ones(len(sites["b"]), dtype=torch.bool, device=pose.device))
        a, st = math.radians(c.coarse_angle_deg), math.radians(c.coarse_angle_step_deg)
        deltas = torch.arange(-a, a + 1e-9, st, dtype=pose.dtype, device=pose.device)
        coords = ([5] if sk.root_dof == 6 else []) + list(range(sk.root_dof, D))
        for d in coords:
            if d == 5:  # yaw about the vertical: a left rotation of the whole body about its root
                hyps = sk.apply_update(pose[:, None].expand(-1, len(deltas), -1), _yaw_twist(pose, deltas))
                moved = torch.ones(len(sites["b"]), dtype=torch.bool, device=pose.device)
            else:
                hyps = pose[:, None].repeat(1, len(deltas), 1)
                hyps[..., d] += deltas
                lim = torch.as_tensor(sk.limits[d], dtype=pose.dtype, device=pose.device)
                hyps[..., d] = hyps[..., d].clamp(lim[0], lim[1])
                moved = dof_mask[:, d]
            pose = best_of(hyps, moved)
        return pose

    def _responses(self, maps: PaddedMaps, frames: torch.Tensor, sites: dict[str, torch.Tensor], tens: dict[str, Any]) -> torch.Tensor:
        """Mask responses of the sites at their projections under segment transforms ``frames (B, S, 4, 4)``."""
        X = _site_points(frames, sites["b"], sites["seg"], sites["local"])
        pix, _, _ = tens["cams"].project_sites(X, sites["v"])
        resp, inside = mask_responses(maps, sites["image"], pix[:, None, :], sites["kernel"])
        return torch.where(inside[:, 0], resp[:, 0], torch.zeros_like(resp[:, 0]))

    def _gauss_newton(self, pose: torch.Tensor, sites: dict[str, torch.Tensor], target: torch.Tensor,
                      tens: dict[str, Any], B: int, predicted: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Robust GN/LM steps on the normal residuals ``n . (u(pose) - target)`` with the matches fixed."""
        c = self.cfg
        sk = self.model.skeleton
        b, v = sites["b"], sites["v"]
        seg, local = sites["seg"], sites["local"]
        mask = tens["dof_mask"][seg]  # (M, D)
        normal = sites["normal"]
        root = sk.root_dof
        prior_w = torch.full((sk.num_dofs,), c.prior_weight, dtype=torch.float64, device=pose.device)
        prior_w[:root] = 0.0
        for it in range(c.gn_iters + 1):  # the last pass only measures the residuals, for the failure test
            frames, twists = sk.segment_transforms_and_twists(pose)
            X = _site_points(frames, b, seg, local)
            pix, _, Jp = tens["cams"].project_sites(X, v)
            r = ((pix - target) * normal).sum(-1)
            w, sigma = tukey_weights(r, b, B, min_sigma=c.min_sigma_px)
            w = w if c.robust else torch.ones_like(r)
            if it == c.gn_iters:
                break
            JX = point_jacobian(twists[b], X[:, None, :], mask[:, None, :])[:, 0]  # (M, 3, D)
            Jr = ((normal[:, :, None] * Jp).sum(1)[:, None, :] @ JX)[:, 0]  # (M, D)
            offset = torch.zeros(B, sk.num_dofs, dtype=torch.float64, device=pose.device)
            offset[:, root:] = (pose - predicted)[:, root:].double()
            delta, _ = damped_step(Jr, r, w, b, B, damping=c.damping, ridge=c.ridge, prior_weight=prior_w, prior_offset=offset)
            delta[:, root:] = delta[:, root:].clamp(-c.max_step_rad, c.max_step_rad)
            pose = sk.apply_update(pose, delta.to(pose.dtype))
        good = torch.zeros(B, dtype=pose.dtype, device=pose.device).index_add_(0, b, (w > 0).to(pose.dtype))
        wsum = torch.zeros(B, dtype=pose.dtype, device=pose.device).index_add_(0, b, w)
        resid = torch.zeros(B, dtype=pose.dtype, device=pose.device).index_add_(0, b, w * r.abs()) / wsum.clamp(min=1e-9)
        return pose, {"good": good, "residual": torch.where(wsum > 0, resid, torch.full_like(resid, torch.inf)),
                      "sigma": sigma.nan_to_num(torch.inf)}


def _site_points(frames: torch.Tensor, b: torch.Tensor, seg: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """World points of sites: ``frames (B, S, 4, 4)``, item ``b (M,)``, segment ``seg (M,)``, ``local (M, 3)`` -> ``(M, 3)``."""
    F = frames[b, seg]
    return (F[:, :3, :3] @ local[..., None])[..., 0] + F[:, :3, 3]


def _yaw_twist(pose: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """Update coordinates rotating the body by each of ``angles (H,)`` about the vertical through its root position.

    Returns:
        ``(B, H, D)`` for ``pose (B, D)``.
    """
    omega = torch.zeros(len(angles), 3, dtype=pose.dtype, device=pose.device)
    omega[:, 2] = angles
    delta = torch.zeros(pose.shape[0], len(angles), pose.shape[1], dtype=pose.dtype, device=pose.device)
    delta[..., 3:6] = omega
    delta[..., 0:3] = -torch.cross(omega.expand(pose.shape[0], -1, -1), pose[:, None, 0:3].expand(-1, len(angles), -1), dim=-1)
    return delta


def _pose_difference(skeleton, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Update coordinates ``delta`` with ``apply_update(a, delta) = b`` (root: left twist ``log(G_b G_a^-1)``)."""
    delta = b - a
    if skeleton.root_dof == 6:
        Ga = make_transform(rotvec_to_rotmat(a[..., 3:6]), a[..., 0:3])
        Gb = make_transform(rotvec_to_rotmat(b[..., 3:6]), b[..., 0:3])
        delta = torch.cat([se3_log(Gb @ torch.linalg.inv(Ga)), delta[..., 6:]], dim=-1)
    return delta
