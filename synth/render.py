"""Offscreen rendering of the grid suit with pyrender (EGL by default, OSMesa as a fallback).

Camera convention: our cameras are OpenCV pinholes (DESIGN.md) with pixel ``(0, 0)`` at the *centre* of the
top-left pixel; OpenGL puts pixel centres at half-integers, so the principal point handed to
``pyrender.IntrinsicsCamera`` is ``(cx + 0.5, cy + 0.5)``. The OpenGL camera looks down its ``-z`` with
``+y`` up, i.e. its pose is ``[R^T diag(1, -1, -1) | C]``. Lens distortion, which OpenGL cannot render, is
applied afterwards by remapping the pinhole image (``cv2.undistortPoints`` gives, for every distorted pixel,
where it lies in the pinhole image). A fisheye camera is rendered as a cube map of pinhole faces remapped to its
lens (:mod:`synth.fisheye`). Output images are 8-bit grey, ``(H, W)``.

Occluders (:mod:`synth.occluders`) are extra meshes of the same scene, made visible only while their own view is
drawn; a view with an occluder is rendered twice per frame (the body alone, to place the occluder and to
measure what it hides, then the whole scene).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import torch
import trimesh

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import transform_local_points
from suittrack.body.suit import SegmentGrid, Suit, SuitSegment
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from synth.cloth import ClothSlip
from synth.fisheye import FisheyeView
from synth.mesh import CrossJitter, grid_texture, jittered_crosses, segment_mesh
from synth.occluders import (
    OccluderConfig,
    hidden_fraction,
    occluder_pieces,
    piece_mesh,
    piece_pose,
    place_occluder,
)
from synth.sensor import REALISM_NON_NEGATIVE, camera_gains, check_realism, finish_image

__all__ = [
    "RenderConfig",
    "RenderedViews",
    "SuitRenderer",
    "appearance_levels",
    "capture_renderer",
    "clutter_background",
    "distortion_map",
    "gl_camera",
    "import_pyrender",
]

_GL_PID: int | None = None  # the process that created this module's first OpenGL context


def import_pyrender():
    """Import pyrender headless: ``PYOPENGL_PLATFORM`` (default ``egl``) is set before the import."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        import pyrender
    except Exception as exc:  # pragma: no cover - depends on the machine's GL
        raise SuitTrackError(
            f"cannot import pyrender with PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']} ({exc}); "
            "install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1, or set PYOPENGL_PLATFORM=osmesa "
            "with libosmesa6"
        ) from None
    return pyrender


@dataclass
class RenderConfig:
    """How frames are rendered.

    Attributes:
        shading: ``flat`` (texture only) or ``lit`` (a key light and ambient).
        background: ``plain`` (uniform ``background_level``) or ``cluttered`` (random shapes and lines).
        background_level: grey of the plain background, ``[0, 1]``.
        suit_level / line_level: grey of the suit and of its lines, ``[0, 1]``.
        noise_sigma: Gaussian image noise, grey levels (0..255 scale).
        blur_px: Gaussian blur sigma, pixels (applied before the noise).
        cross_jitter_mm: model mismatch, tangential jitter of each rendered cross (sigma, mm).
        dim_error_pct: model mismatch, each rendered segment's radii and ring heights scaled by 1 +/- this.
        texel_mm: texture resolution on the surface.
        fisheye_oversample: a fisheye camera's cube-map faces have this many times its focal length.
        exposure_s: shutter open time, seconds: the frame is the mean of sub-frames rendered at poses interpolated
            across ``[t - e/2, t + e/2]`` (:mod:`synth.shutter`; dataset writer only).
        readout_s: rolling shutter: row ``r`` is exposed at ``t + r / H * readout_s`` (:mod:`synth.shutter`).
        subframes: sub-frames per exposure and row bands per readout; 0: from the image motion (at most 1 px apart).
        codec: ``none``, ``jpeg`` (each image through ``cv2.imencode``) or ``h264`` (each camera's frames through
            libx264, dataset writer only): the frames are the decoded images (:mod:`synth.sensor`).
        quality: jpeg: ``IMWRITE_JPEG_QUALITY`` 1..100; h264: constant rate factor ``round(51 (100 - quality) / 100)``.
        gain_spread: each camera's gain drawn uniformly in ``[1 - g, 1 + g]`` (seeded).
        vignetting: relative fall-off at the image corners, ``1 - v (r / r_corner)^2``.
        light_motion_deg_s: lit shading: the key light's azimuth turns at this rate, degrees per second.
        shot_sigma: shot noise, sigma in grey levels at full scale (255): the noise variance is
            ``noise_sigma^2 + shot_sigma^2 g / 255`` at grey ``g``.
        calib_error_px: the calibration written to the dataset is perturbed so that the true 3-D points reproject
            with this RMS error (pixels) against it; the images use the true cameras (:mod:`synth.calib_error`).
        sync_jitter_ms: per-camera time offsets, Gaussian sigma in milliseconds: camera ``v`` renders the motion at
            ``t + offset_v`` (:mod:`synth.shutter`).
        cloth_slip_mm: the printed grid slides and stretches over the body by a smooth field driven by the pose,
            of this RMS over the crosses (mm); the ground-truth model stays the un-slipped one (:mod:`synth.cloth`).
    """

    shading: str = "flat"
    background: str = "plain"
    background_level: float = 0.45
    suit_level: float = 0.06
    line_level: float = 0.94
    noise_sigma: float = 0.0
    blur_px: float = 0.0
    cross_jitter_mm: float = 0.0
    dim_error_pct: float = 0.0
    texel_mm: float = 1.5
    fisheye_oversample: float = 1.5
    exposure_s: float = 0.0
    readout_s: float = 0.0
    subframes: int = 0
    codec: str = "none"
    quality: int = 90
    gain_spread: float = 0.0
    vignetting: float = 0.0
    light_motion_deg_s: float = 0.0
    shot_sigma: float = 0.0
    calib_error_px: float = 0.0
    sync_jitter_ms: float = 0.0
    cloth_slip_mm: float = 0.0

    def __post_init__(self) -> None:
        if self.shading not in ("flat", "lit"):
            raise SuitTrackError(f"render.shading: expected 'flat' or 'lit', got {self.shading!r}")
        if self.background not in ("plain", "cluttered"):
            raise SuitTrackError(f"render.background: expected 'plain' or 'cluttered', got {self.background!r}")
        if not float(self.fisheye_oversample) > 0:
            raise SuitTrackError(f"render.fisheye_oversample: expected a number > 0, got {self.fisheye_oversample}")
        for name in ("noise_sigma", "blur_px", "cross_jitter_mm", "dim_error_pct", *REALISM_NON_NEGATIVE):
            if not float(getattr(self, name)) >= 0:
                raise SuitTrackError(f"render.{name}: expected a number >= 0, got {getattr(self, name)}")
        check_realism(self)


@dataclass
class RenderedViews:
    """One pose rendered in some views (:meth:`SuitRenderer.render_views`), one entry per rendered view.

    Attributes:
        images: ``(H, W)`` uint8 grey images.
        depths: ``(H, W)`` float32 depth of the whole scene (suit and occluder), metres along the optical axis,
            0 where nothing is seen.
        body_depths: ``(H, W)`` float32 depth of the suit alone (the same array as ``depths`` in a view without an
            occluder).
        occluded: ``(V,)`` part of the suit's silhouette hidden by the occluder, measured on the render (0 in a
            view without one, NaN where the suit is not seen at all).
    """

    images: list[np.ndarray]
    depths: list[np.ndarray]
    body_depths: list[np.ndarray]
    occluded: np.ndarray


def clutter_background(width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """A cluttered grey background: smooth shading, rectangles, discs and thin bright lines.

    Returns:
        ``(height, width)`` uint8.
    """
    small = rng.uniform(40, 200, (6, 8)).astype(np.float32)
    img = cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    for _ in range(25):
        x, y = rng.integers(0, width), rng.integers(0, height)
        w, h = rng.integers(10, width // 3), rng.integers(10, height // 3)
        cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), float(rng.uniform(0, 255)), -1)
    for _ in range(12):
        c = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        cv2.circle(img, c, int(rng.integers(5, 60)), float(rng.uniform(0, 255)), -1)
    for _ in range(20):
        p, q = rng.integers(0, [width, height], 2), rng.integers(0, [width, height], 2)
        cv2.line(
            img,
            tuple(int(a) for a in p),
            tuple(int(a) for a in q),
            float(rng.uniform(180, 255)),
            int(rng.integers(1, 4)),
            cv2.LINE_AA,
        )
    return np.clip(img, 0, 255).astype(np.uint8)


class SuitRenderer:
    """Renders a body model dressed in its suit from a rig of cameras.

    The rendered suit may depart from the model (``RenderConfig.cross_jitter_mm``, ``dim_error_pct``): the
    renderer then dresses the skeleton with a perturbed suit, and :meth:`crosses` gives the true (rendered)
    cross positions. An OpenGL context is created lazily on the first render, in the calling process, so an
    instance can be built in a parent process and used in DataLoader workers.

    Args:
        model: skeleton and suit of the person.
        cameras: the rig; every camera must have zero skew.
        config: rendering options.
        seed: seeds the mismatch, the clutter and the noise.
        occluders: objects in front of the suit in some views (:mod:`synth.occluders`; seeded by their own
            ``seed``), or ``None``.
    """

    def __init__(
        self,
        model: BodyModel,
        cameras: Cameras,
        config: RenderConfig | None = None,
        seed: int = 0,
        occluders: OccluderConfig | None = None,
    ) -> None:
        self.model, self.cameras, self.config = model, cameras, config or RenderConfig()
        if (cameras.K[:, 0, 1].abs() > 1e-9).any():
            raise SuitTrackError("render: cameras with skew (K[0,1] != 0) cannot be rendered")
        self.seed = seed
        self.occluders = occluders if occluders is not None and occluders.views else None
        self._occ_pieces, self._occ_offsets = {}, {}
        if self.occluders is not None:
            self.occluders.check_views(len(cameras))
            for v in self.occluders.views:
                occ_rng = np.random.default_rng([self.occluders.seed, v])
                self._occ_offsets[v] = occ_rng.uniform(-1.0, 1.0, 2) * np.asarray(self.occluders.offset)
                self._occ_pieces[v] = occluder_pieces(self.occluders.kind, occ_rng)
        rng = np.random.default_rng([seed, 1])
        self.suit, self.jitter = self._perturbed_suit(rng)
        self._cross_local = [jittered_crosses(s, j) for s, j in zip(self.suit.segments, self.jitter)]
        self._cross_segment = np.concatenate([np.full(len(c), i) for i, c in enumerate(self._cross_local)])
        self._backgrounds = [self._background(i, np.random.default_rng([seed, 2, i])) for i in range(len(cameras))]
        self._set_lenses()
        self.gains = camera_gains(float(self.config.gain_spread), len(cameras), seed)
        slip = float(self.config.cloth_slip_mm)
        self.cloth = ClothSlip(self.suit, model.skeleton, slip, seed) if slip > 0 else None
        self._gl: dict | None = None
        self._pid: int | None = None
        self._raw = False  # render_views(raw=True): images before the lens, sensor and codec

    # ------------------------------------------------------------------ set-up
    def _perturbed_suit(self, rng: np.random.Generator) -> tuple[Suit, list[CrossJitter]]:
        cfg = self.config
        segments, jitters = [], []
        for seg in self.model.suit.segments:
            if cfg.dim_error_pct > 0:
                radial, axial = 1 + cfg.dim_error_pct / 100 * rng.choice([-1.0, 1.0], 2)
                shape = seg.shape.scaled(radial, axial)
                seg = SuitSegment(
                    seg.name, shape, SegmentGrid(seg.grid.rings * axial, seg.grid.meridians, seg.grid.line_width)
                )
            segments.append(seg)
            jitters.append(
                CrossJitter.random(seg, cfg.cross_jitter_mm / 1000, rng)
                if cfg.cross_jitter_mm > 0
                else CrossJitter.none(seg.grid)
            )
        return Suit(segments), jitters

    def _background(self, i: int, rng: np.random.Generator) -> np.ndarray:
        w, h = (int(s) for s in self.cameras.sizes[i].tolist())
        if self.config.background == "cluttered":
            return clutter_background(w, h, rng)
        return np.full((h, w), round(255 * self.config.background_level), np.uint8)

    def _set_lenses(self) -> None:
        """Each view's lens remap: a pinhole distortion map, or a fisheye cube map (:mod:`synth.fisheye`)."""
        cams = self.cameras
        wide = [i for i in range(len(cams)) if bool(cams.fisheye[i])]
        if self.occluders is not None and set(wide) & set(self.occluders.views):
            raise SuitTrackError(
                f"occluders.views: fisheye camera(s) {[cams.names[i] for i in wide]} cannot hold an "
                "occluder (it is placed with the pinhole model); list pinhole views only"
            )
        self._fisheye = [
            FisheyeView.build(cams, i, float(self.config.fisheye_oversample)) if i in wide else None
            for i in range(len(cams))
        ]
        self._distort_maps = [None if i in wide else distortion_map(cams, i) for i in range(len(cams))]
        if wide and not hasattr(self, "_mesh_vertices"):
            self._mesh_vertices = [np.asarray(segment_mesh(seg.shape).vertices) for seg in self.suit.segments]

    def _setup_gl(self) -> dict:
        global _GL_PID
        if _GL_PID is not None and os.getpid() != _GL_PID:
            raise SuitTrackError(
                "render: this process was forked from one that already rendered (OpenGL does not "
                "survive fork); use DataLoader(..., multiprocessing_context='spawn')"
            )
        pyrender = import_pyrender()
        _GL_PID = os.getpid()
        cfg = self.config
        scene = pyrender.Scene(
            bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[1.0, 1.0, 1.0] if cfg.shading == "flat" else [0.35] * 3
        )
        nodes, seg_meshes = [], []
        for seg, jit in zip(self.suit.segments, self.jitter):
            tex = grid_texture(seg, jit, texel_m=cfg.texel_mm / 1000, base=cfg.suit_level, line=cfg.line_level)
            texture = _sharp_texture_class(pyrender)(source=np.repeat(tex[..., None], 3, -1), source_channels="RGB")
            material = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=texture, baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0, roughnessFactor=1.0
            )
            tri = segment_mesh(seg.shape)
            nodes.append(scene.add(pyrender.Mesh.from_trimesh(tri, material=material, smooth=cfg.shading == "lit")))
            seg_meshes.append((tri, material))
        light_node = None
        if cfg.shading == "lit":
            light = pyrender.DirectionalLight(color=np.ones(3), intensity=3.0)
            light_node = scene.add(light, pose=_look_down_pose())
        occluder_nodes = {}
        for v, pieces in self._occ_pieces.items():
            occluder_nodes[v] = []
            for piece in pieces:
                texture = pyrender.Texture(source=np.repeat(piece.texture[..., None], 3, -1), source_channels="RGB")
                material = pyrender.MetallicRoughnessMaterial(
                    baseColorTexture=texture,
                    baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                    metallicFactor=0.0,
                    roughnessFactor=1.0,
                    doubleSided=True,
                )
                mesh = pyrender.Mesh([pyrender.Primitive(**piece_mesh(piece), material=material)], is_visible=False)
                occluder_nodes[v].append((scene.add(mesh), piece))
        gl = {
            "scene": scene,
            "nodes": nodes,
            "cams": [],
            "renderer": None,
            "occluders": occluder_nodes,
            "light": light_node,
            "segments": seg_meshes,  # (trimesh, material) per segment, for the cloth slip's per-pose meshes
        }
        self._add_cameras(gl, pyrender)
        flags = pyrender.RenderFlags.RGBA | (
            pyrender.RenderFlags.FLAT if cfg.shading == "flat" else pyrender.RenderFlags.NONE
        )
        gl["flags"] = flags
        return gl

    def _add_cameras(self, gl: dict, pyrender) -> None:
        for node in gl["cams"]:
            gl["scene"].remove_node(node)
        for node in gl.get("faces", {}).values():
            for face in node:
                gl["scene"].remove_node(face)
        gl["cams"], gl["faces"] = [], {}
        for i in range(len(self.cameras)):
            gl["cams"].append(_add_gl_camera(gl["scene"], pyrender, self.cameras, i))
            if self._fisheye[i] is not None:  # the node above is never drawn: its faces are
                faces = self._fisheye[i].faces
                gl["faces"][i] = [_add_gl_camera(gl["scene"], pyrender, faces, k) for k in range(6)]
        drawn = [size for i, size in enumerate(self.cameras.sizes.tolist()) if self._fisheye[i] is None]
        drawn += [[view.face_size] * 2 for view in self._fisheye if view is not None]
        sizes = sorted({tuple(int(s) for s in size) for size in drawn})
        if gl["renderer"] is None:
            gl["renderer"] = pyrender.OffscreenRenderer(*sizes[0])
        _check_sizes(gl["renderer"], sizes, self.cameras)

    @staticmethod
    def _draw(gl: dict, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Render the scene at ``size = (w, h)``: one renderer (one GL context, to which the scene's meshes are bound)
        for every camera; its framebuffer follows the camera's size, so a rig of mixed resolutions renders each view
        at its own size."""
        renderer = gl["renderer"]
        renderer.viewport_width, renderer.viewport_height = size
        return renderer.render(gl["scene"], flags=gl["flags"])

    def set_cameras(self, cameras: Cameras) -> None:
        """Render from another rig from now on (the suit, its mismatch and the seed stay)."""
        if (cameras.K[:, 0, 1].abs() > 1e-9).any():
            raise SuitTrackError("render: cameras with skew (K[0,1] != 0) cannot be rendered")
        if self.occluders is not None:
            self.occluders.check_views(len(cameras))
        same_sizes = len(cameras) == len(self.cameras) and bool((cameras.sizes == self.cameras.sizes).all())
        self.cameras = cameras
        self.gains = camera_gains(float(self.config.gain_spread), len(cameras), self.seed)
        if not same_sizes:
            self._backgrounds = [
                self._background(i, np.random.default_rng([self.seed, 2, i])) for i in range(len(cameras))
            ]
        self._set_lenses()
        if self._gl is not None and self._pid == os.getpid():
            self._add_cameras(self._gl, import_pyrender())

    # ------------------------------------------------------------------ rendering
    def crosses(self, pose: np.ndarray) -> np.ndarray:
        """World positions of the rendered crosses (jitter and scaling included).

        Args:
            pose: ``(D,)`` or ``(T, D)``.

        Returns:
            ``(C, 3)`` or ``(T, C, 3)``, in the order of ``model.suit.crosses()``.
        """
        pose_t = torch.as_tensor(np.asarray(pose, float), dtype=torch.float64)
        frames = self.model.skeleton.segment_transforms(pose_t)
        local = torch.as_tensor(np.concatenate(self._cross_local))
        return transform_local_points(frames, torch.as_tensor(self._cross_segment), local).numpy()

    def render(
        self, pose: np.ndarray, frame_index: int = 0, views: list[int] | None = None
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Render one pose in every view.

        Args:
            pose: ``(D,)`` pose vector.
            frame_index: seeds this frame's image noise.
            views: camera indices to render (default all).

        Returns:
            Grey images ``(H, W)`` uint8 and depth maps ``(H, W)`` float32 (metres along the optical axis, 0 where
            nothing of the suit, or of an occluder, is seen), one per view; after distortion where the camera has
            any. :meth:`render_views` also gives the suit's own depth and the occluded fractions.
        """
        out = self.render_views(pose, frame_index, views)
        return out.images, out.depths

    def render_views(
        self,
        pose: np.ndarray,
        frame_index: int = 0,
        views: list[int] | None = None,
        raw: bool = False,
        time_s: float = 0.0,
    ) -> RenderedViews:
        """Render one pose in every view, with the occluders of :attr:`occluders` in their views.

        Args:
            pose: ``(D,)`` pose vector.
            frame_index: seeds this frame's image noise.
            views: camera indices to render (default all).
            raw: give the irradiance ``(H, W)`` float32 (0..255) before the lens, sensor and codec
                (:func:`synth.sensor.finish_image`, which the caller applies after averaging sub-frames).
            time_s: the scene's time, seconds (moves the light of ``light_motion_deg_s``).

        Returns:
            Images, depths, the suit's own depths and the measured occluded fractions ``(V,)``.
        """
        if self._gl is None or self._pid != os.getpid():
            self._gl, self._pid = self._setup_gl(), os.getpid()
        gl = self._gl
        if gl["light"] is not None and self.config.light_motion_deg_s != 0:
            gl["scene"].set_pose(
                gl["light"], _turned(_look_down_pose(), np.radians(self.config.light_motion_deg_s) * time_s)
            )
        self._raw = raw
        frames = self.model.skeleton.segment_transforms(
            torch.as_tensor(np.asarray(pose, float), dtype=torch.float64)
        ).numpy()
        if self.cloth is not None:
            self._slip(gl, pose)
        for node, T in zip(gl["nodes"], frames):
            gl["scene"].set_pose(node, T)
        views = list(range(len(self.cameras))) if views is None else list(views)
        images, depths, body_depths, occluded = [], [], [], np.zeros(len(views))
        vertices = None
        if any(view is not None for view in self._fisheye):
            vertices = np.concatenate([v @ T[:3, :3].T + T[:3, 3] for v, T in zip(self._mesh_vertices, frames)])
        for k, i in enumerate(views):
            if self._fisheye[i] is not None:
                grey, alpha, depth = self._render_fisheye(gl, i, vertices)
                body_depth = depth
                img = grey + self._backgrounds[i] * (1.0 - alpha)
                self._finish(img, depth, body_depth, frame_index, i, images, depths, body_depths)
                continue
            gl["scene"].main_camera_node = gl["cams"][i]
            size = tuple(int(s) for s in self.cameras.sizes[i].tolist())
            rgba, depth = self._draw(gl, size)
            body_depth = depth
            if i in gl["occluders"]:
                rgba, depth = self._render_occluded(gl, i, size, body_depth, rgba, depth)
            grey, alpha = self._grey(rgba)
            img = grey * alpha + self._backgrounds[i] * (1.0 - alpha)
            if self._distort_maps[i] is not None:
                mx, my = self._distort_maps[i]
                img = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderValue=float(self._backgrounds[i].mean()))
                remapped = cv2.remap(depth, mx, my, cv2.INTER_NEAREST, borderValue=0.0)
                body_depth = (
                    remapped
                    if body_depth is depth
                    else cv2.remap(body_depth, mx, my, cv2.INTER_NEAREST, borderValue=0.0)
                )
                depth = remapped
            if i in gl["occluders"]:
                occluded[k] = hidden_fraction(body_depth, depth)
            self._finish(img, depth, body_depth, frame_index, i, images, depths, body_depths)
        return RenderedViews(images, depths, body_depths, occluded)

    def _grey(self, rgba: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grey ``(H, W)`` float32 (0..255) and alpha ``(H, W)`` float32 (0..1) of a rendered RGBA image."""
        if self.config.shading == "flat":
            grey = rgba[..., 0].astype(np.float32)
        else:
            grey = rgba[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
        return grey, rgba[..., 3].astype(np.float32) / 255.0

    def _finish(
        self,
        img: np.ndarray,
        depth: np.ndarray,
        body_depth: np.ndarray,
        frame_index: int,
        i: int,
        images: list,
        depths: list,
        body_depths: list,
    ) -> None:
        """Lens, sensor and codec (:func:`synth.sensor.finish_image`) of view ``i``'s image, unless rendering raw,
        appended with its depths to the lists."""
        if self._raw:
            images.append(img.astype(np.float32))
        else:
            images.append(self.finish(img, frame_index, i))
        depths.append(depth.astype(np.float32))
        body_depths.append(depths[-1] if body_depth is depth else body_depth.astype(np.float32))

    def _slip(self, gl: dict, pose: np.ndarray) -> None:
        """Replace each segment's mesh by one whose texture coordinates follow the cloth slip at ``pose``
        (:mod:`synth.cloth`; the same materials, so the textures stay uploaded)."""
        pyrender = import_pyrender()
        uvs = self.cloth.texture_coords(pose, [np.asarray(tri.visual.uv) for tri, _ in gl["segments"]])
        for k, ((tri, material), uv) in enumerate(zip(gl["segments"], uvs)):
            moved = trimesh.Trimesh(tri.vertices, tri.faces, process=False)
            moved.visual = trimesh.visual.TextureVisuals(uv=uv)
            gl["scene"].remove_node(gl["nodes"][k])
            mesh = pyrender.Mesh.from_trimesh(moved, material=material, smooth=self.config.shading == "lit")
            gl["nodes"][k] = gl["scene"].add(mesh)

    def finish(self, img: np.ndarray, frame_index: int, i: int) -> np.ndarray:
        """View ``i``'s irradiance ``(H, W)`` float32 (0..255) through its lens, sensor and the JPEG codec: ``(H, W)``
        uint8 (:func:`synth.sensor.finish_image`, the noise seeded by the frame and view)."""
        return finish_image(img, self.config, float(self.gains[i]), (self.seed, 3, frame_index, i))

    def _render_fisheye(self, gl: dict, i: int, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fisheye view ``i``: the cube-map faces that see the posed meshes' ``vertices (P, 3)``, remapped
        (:meth:`synth.fisheye.FisheyeView.compose`): premultiplied grey, alpha and depth ``(H, W)``."""
        view = self._fisheye[i]
        renders = {}
        for face in view.faces_seeing(vertices):
            gl["scene"].main_camera_node = gl["faces"][i][face]
            rgba, depth = self._draw(gl, (view.face_size, view.face_size))
            grey, alpha = self._grey(rgba)
            renders[face] = (grey * alpha, alpha, depth)
        return view.compose(renders)

    def _render_occluded(
        self, gl: dict, i: int, size: tuple[int, int], body_depth: np.ndarray, rgba: np.ndarray, depth: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Place view ``i``'s occluder on the suit's silhouette and render the scene again with it."""
        nodes = gl["occluders"][i]
        placed = place_occluder(
            [p for _, p in nodes], body_depth > 0, self._occ_offsets[i], float(self.occluders.fraction)
        )
        if placed is None:  # the suit is not in this view: nothing to hide
            return rgba, depth
        anchor, scale = placed
        K, R = self.cameras.K[i].double().numpy(), self.cameras.R[i].double().numpy()
        centre = self.cameras.centers[i].double().numpy()
        for node, piece in nodes:
            gl["scene"].set_pose(
                node, piece_pose(K, R, centre, anchor, scale, float(self.occluders.distance) * piece.depth)
            )
            node.mesh.is_visible = True
        try:
            return self._draw(gl, size)
        finally:
            for node, _ in nodes:
                node.mesh.is_visible = False

    def close(self) -> None:
        """Release the OpenGL renderers (also done when the renderer is garbage-collected)."""
        if self._gl is not None and self._pid == os.getpid() and self._gl["renderer"] is not None:
            _release(self._gl["renderer"])
        self._gl = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_gl"], state["_pid"] = None, None  # GL contexts do not cross processes
        return state


def gl_camera(pyrender, cameras: Cameras, i: int) -> tuple[object, np.ndarray]:
    """Camera ``i`` of a rig as a ``pyrender.IntrinsicsCamera`` and its ``(4, 4)`` pose in the scene (module
    docstring: the principal point shifted by half a pixel, the OpenGL axes)."""
    K = cameras.K[i].double().numpy()
    cam = pyrender.IntrinsicsCamera(K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5, znear=0.05, zfar=100.0)
    pose = np.eye(4)
    pose[:3, :3] = cameras.R[i].double().numpy().T @ np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = cameras.centers[i].double().numpy()
    return cam, pose


def distortion_map(cameras: Cameras, i: int) -> tuple[np.ndarray, np.ndarray] | None:
    """For camera ``i`` with lens distortion, the ``cv2.remap`` maps ``(H, W)`` float32 ``x, y`` that take its
    rendered pinhole image to the distorted one (``None`` without distortion)."""
    dist = cameras.dist[i].double().numpy()
    if not np.abs(dist).max() > 0:
        return None
    w, h = (int(s) for s in cameras.sizes[i].tolist())
    K = cameras.K[i].double().numpy()
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([uu, vv], -1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pix, K, dist, P=K).reshape(h, w, 2).astype(np.float32)
    return ideal[..., 0], ideal[..., 1]


def appearance_levels(images: list[np.ndarray]) -> dict[str, float]:
    """Estimate the grey levels of a capture of the suit, for rendering look-alike images.

    The background is the commonest grey (it fills most of each frame), the suit the commonest grey darker than
    the background by more than 30 levels, the lines the median of the greys brighter than halfway from the
    background to white. A level with no pixels keeps :class:`RenderConfig`'s default.

    Args:
        images: ``V`` grey ``(H, W)`` uint8 images.

    Returns:
        ``background_level``, ``suit_level`` and ``line_level`` in ``[0, 1]``.
    """
    if not images:
        raise SuitTrackError("appearance_levels: no images")
    hist = sum(np.bincount(np.asarray(im, np.uint8).ravel(), minlength=256) for im in images)
    default = RenderConfig()
    background = int(np.argmax(hist))
    dark = hist[: max(background - 30, 0)]
    suit = int(np.argmax(dark)) if dark.sum() else round(default.suit_level * 255)
    bright = hist[(background + 256) // 2 :]
    if bright.sum():
        line = (background + 256) // 2 + int(np.searchsorted(np.cumsum(bright), bright.sum() / 2))
    else:
        line = round(default.line_level * 255)
    return {"background_level": background / 255, "suit_level": suit / 255, "line_level": line / 255}


def capture_renderer(
    cameras: Cameras, images: list[np.ndarray], blur_px: float = 0.0
) -> Callable[[BodyModel, np.ndarray], list[np.ndarray]]:
    """A renderer of body models that look like a capture (flat shading, plain background, the capture's grey
    levels from :func:`appearance_levels`), for the acquisition's bias correction
    (:func:`suittrack.acquire.pipeline.debias`).

    Args:
        cameras: the capture's rig; images: its ``V`` grey ``(H, W)`` uint8 images; blur_px: Gaussian blur of the
            renders, pixels (the capture's optical blur, where known).

    Returns:
        ``render(model, pose (D,)) -> V`` grey ``(H, W)`` uint8 images.
    """
    config = RenderConfig(shading="flat", background="plain", blur_px=blur_px, **appearance_levels(images))

    def render(model: BodyModel, pose: np.ndarray) -> list[np.ndarray]:
        renderer = SuitRenderer(model, cameras, config)
        try:
            return renderer.render(np.asarray(pose, float))[0]
        finally:
            renderer.close()

    return render


def _add_gl_camera(scene, pyrender, cameras: Cameras, i: int):
    """Add pinhole ``i`` of ``cameras`` to the pyrender ``scene`` (:func:`gl_camera`) and return its node."""
    cam, pose = gl_camera(pyrender, cameras, i)
    return scene.add(cam, pose=pose)


def _check_sizes(renderer, sizes: list[tuple[int, int]], cameras: Cameras) -> None:
    """Refuse image sizes this OpenGL context cannot render (one line naming the cameras): larger than its
    renderbuffer or viewport limit, or mixed sizes on a platform without resizable framebuffers (OSMesa)."""
    from OpenGL import GL

    renderer._platform.make_current()
    limit = min(
        int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE)), *(int(v) for v in GL.glGetIntegerv(GL.GL_MAX_VIEWPORT_DIMS))
    )
    named = {
        size: [n for n, s in zip(cameras.names, cameras.sizes.tolist()) if tuple(int(v) for v in s) == size]
        for size in sizes
    }
    for (w, h), names in named.items():
        if max(w, h) > limit:
            raise SuitTrackError(
                f"rig.image_size: {', '.join(names)} {w}x{h} is larger than this OpenGL's limit of "
                f"{limit} pixels per side"
            )
    if len(sizes) > 1 and not renderer._platform.supports_framebuffers():
        listed = "; ".join(f"{', '.join(n)} {w}x{h}" for (w, h), n in named.items())
        raise SuitTrackError(
            f"render: cameras of different image sizes ({listed}) need EGL (PYOPENGL_PLATFORM=egl); "
            f"this platform renders one size (pass rig.image_size=[w,h] to rescale them all)"
        )


def _release(renderer) -> None:
    """Free an ``OffscreenRenderer``'s context without ``eglTerminate``: pyrender's ``delete`` terminates the
    process-wide EGL display, which breaks every other renderer still alive in the process."""
    platform = renderer._platform
    if platform is None:
        return
    platform.make_current()
    renderer._renderer.delete()
    context = getattr(platform, "_egl_context", None)
    if context is not None:
        from OpenGL.EGL import (
            EGL_NO_CONTEXT,
            EGL_NO_SURFACE,
            eglDestroyContext,
            eglMakeCurrent,
        )

        eglMakeCurrent(platform._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
        eglDestroyContext(platform._egl_display, context)
        platform._egl_context = None
        platform._egl_display = None  # never eglTerminate: the display is shared by the whole process
    else:
        platform.delete_context()
    renderer._renderer = renderer._platform = None


def _sharp_texture_class(pyrender):
    """``pyrender.Texture`` sampled one mipmap level sharper (``GL_TEXTURE_LOD_BIAS = -1``).

    Isotropic trilinear mipmapping picks the level from the most foreshortened direction, so a grid line seen
    at a grazing angle is averaged with the black suit and fades to grey. The bias keeps those lines (visible
    crosses on white: 92.5 % -> 95.3 % on a walking sequence); 16x anisotropic filtering does as well (95.7 %)
    but costs 30-40 % of the render time on Mesa's llvmpipe.
    """
    from OpenGL import GL

    class SharpTexture(pyrender.Texture):
        def _add_to_context(self):
            super()._add_to_context()
            GL.glBindTexture(self.tex_type, self._texid)
            GL.glTexParameterf(self.tex_type, GL.GL_TEXTURE_LOD_BIAS, -1.0)
            GL.glBindTexture(self.tex_type, 0)

    return SharpTexture


def _turned(pose: np.ndarray, angle: float) -> np.ndarray:
    """``pose (4, 4)`` turned by ``angle`` radians about the world's vertical axis."""
    c, s = np.cos(angle), np.sin(angle)
    out = pose.copy()
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
    return out


def _look_down_pose() -> np.ndarray:
    """A light pose shining from above, in front and to the side."""
    d = np.array([-0.4, -0.3, -1.0])
    z = -d / np.linalg.norm(d)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    return pose
