"""Rendering a calibration board (ChArUco or checkerboard) from a rig, with the suit's pyrender path
(:mod:`synth.render`: the same cameras, half-pixel shift, lens distortion by remapping, backgrounds, blur, noise).

The board is a flat quad in its own frame (:mod:`suittrack.calibrate.board`: ``x`` along its columns, ``y`` down its
rows, ``z`` into the board), its printed face (the texture of :meth:`~suittrack.calibrate.board.Board.image`,
black and white mapped to ``RenderConfig.suit_level`` and ``line_level``) facing ``-z``, a plain mid-grey back
3 mm behind it (a board seen from behind shows no pattern).
"""

from __future__ import annotations

import contextlib
import os

import cv2
import numpy as np

from suittrack.calibrate.board import Board
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from synth.render import (
    RenderConfig,
    _check_sizes,
    _release,
    clutter_background,
    distortion_map,
    gl_camera,
    import_pyrender,
)

__all__ = ["BoardRenderer", "board_quad"]


def board_quad(board: Board) -> tuple[np.ndarray, np.ndarray]:
    """The printed face's corners with the margin: ``(4, 3)`` board-frame points (top left, top right, bottom
    right, bottom left as printed) and their ``(4, 2)`` texture coordinates (pyrender flips images, so ``v = 1``
    is the image's top row)."""
    w, h = board.size_m
    m = board.config.margin * board.config.square_length
    pts = np.array([[-m, -m, 0.0], [w + m, -m, 0.0], [w + m, h + m, 0.0], [-m, h + m, 0.0]])
    uv = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    return pts, uv


class BoardRenderer:
    """Renders one board in every camera of a rig.

    Args:
        board: the board; cameras: the rig (no skew); config: shading, background, levels, blur and noise
            (``cross_jitter_mm`` and ``dim_error_pct`` do not apply); seed: seeds the clutter and the noise;
        px_per_square: the texture's resolution.
    """

    def __init__(
        self,
        board: Board,
        cameras: Cameras,
        config: RenderConfig | None = None,
        seed: int = 0,
        px_per_square: int = 128,
    ) -> None:
        if (cameras.K[:, 0, 1].abs() > 1e-9).any():
            raise SuitTrackError("render: cameras with skew (K[0,1] != 0) cannot be rendered")
        self.board, self.cameras, self.config, self.seed = board, cameras, config or RenderConfig(), seed
        lo, hi = 255 * self.config.suit_level, 255 * self.config.line_level
        self.texture = np.round(lo + (hi - lo) * (board.image(px_per_square) / 255.0)).astype(np.uint8)
        self._backgrounds = []
        for i in range(len(cameras)):
            w, h = (int(s) for s in cameras.sizes[i].tolist())
            rng = np.random.default_rng([seed, 2, i])
            self._backgrounds.append(
                clutter_background(w, h, rng)
                if self.config.background == "cluttered"
                else np.full((h, w), round(255 * self.config.background_level), np.uint8)
            )
        self._maps = [distortion_map(cameras, i) for i in range(len(cameras))]
        self._gl: dict | None = None
        self._pid: int | None = None

    def _primitives(self, pyrender) -> list:
        pts, uv = board_quad(self.board)
        face = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=pyrender.Texture(source=np.repeat(self.texture[..., None], 3, -1), source_channels="RGB"),
            baseColorFactor=[1.0, 1.0, 1.0, 1.0],
            metallicFactor=0.0,
            roughnessFactor=1.0,
        )
        back = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=[0.5, 0.5, 0.5, 1.0], metallicFactor=0.0, roughnessFactor=1.0
        )
        normal = np.tile([0.0, 0.0, -1.0], (4, 1)).astype(np.float32)
        front = pyrender.Primitive(
            positions=pts.astype(np.float32),
            normals=normal,
            texcoord_0=uv.astype(np.float32),
            indices=np.array([[0, 2, 1], [0, 3, 2]]),
            material=face,
        )
        behind = pts + [0.0, 0.0, 0.003]
        rear = pyrender.Primitive(
            positions=behind.astype(np.float32),
            normals=-normal,
            indices=np.array([[0, 1, 2], [0, 2, 3]]),
            material=back,
        )
        return [front, rear]

    def _setup_gl(self) -> dict:
        pyrender = import_pyrender()
        flat = self.config.shading == "flat"
        scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[1.0] * 3 if flat else [0.35] * 3)
        node = scene.add(pyrender.Mesh(self._primitives(pyrender)))
        if not flat:
            scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=3.0), pose=np.diag([1.0, -1.0, -1.0, 1.0]))
        cams = [
            scene.add(c, pose=p) for c, p in (gl_camera(pyrender, self.cameras, i) for i in range(len(self.cameras)))
        ]
        sizes = sorted({tuple(int(s) for s in size) for size in self.cameras.sizes.tolist()})
        renderer = pyrender.OffscreenRenderer(*sizes[0])
        _check_sizes(renderer, sizes, self.cameras)
        flags = pyrender.RenderFlags.RGBA | (pyrender.RenderFlags.FLAT if flat else pyrender.RenderFlags.NONE)
        return {"scene": scene, "node": node, "cams": cams, "renderer": renderer, "flags": flags}

    def render(self, pose: np.ndarray, frame_index: int = 0) -> list[np.ndarray]:
        """Render the board at one pose in every view.

        Args:
            pose: ``(4, 4)`` board frame to world.
            frame_index: seeds this frame's noise.

        Returns:
            ``V`` grey ``(H, W)`` uint8 images.
        """
        if self._gl is None or self._pid != os.getpid():
            self._gl, self._pid = self._setup_gl(), os.getpid()
        gl, cfg = self._gl, self.config
        gl["scene"].set_pose(gl["node"], np.asarray(pose, float))
        images = []
        for i in range(len(self.cameras)):
            gl["scene"].main_camera_node = gl["cams"][i]
            r = gl["renderer"]
            r.viewport_width, r.viewport_height = (int(s) for s in self.cameras.sizes[i].tolist())
            rgba, _ = r.render(gl["scene"], flags=gl["flags"])
            grey = rgba[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
            alpha = rgba[..., 3].astype(np.float32) / 255.0
            img = grey * alpha + self._backgrounds[i] * (1.0 - alpha)
            if self._maps[i] is not None:
                img = cv2.remap(img, *self._maps[i], cv2.INTER_LINEAR, borderValue=float(self._backgrounds[i].mean()))
            if cfg.blur_px > 0:
                img = cv2.GaussianBlur(img, (0, 0), cfg.blur_px)
            if cfg.noise_sigma > 0:
                img = img + np.random.default_rng([self.seed, 3, frame_index, i]).normal(
                    0.0, cfg.noise_sigma, img.shape
                ).astype(np.float32)
            images.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
        return images

    def close(self) -> None:
        """Release the OpenGL context."""
        if self._gl is not None and self._pid == os.getpid():
            _release(self._gl["renderer"])
        self._gl = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()
