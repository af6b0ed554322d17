"""Fisheye views from pinhole renders: a cube map of pinhole faces about each fisheye camera, remapped per pixel.

OpenGL renders pinhole images only, and no single pinhole covers a 180-degree lens. Each fisheye camera therefore
gets six pinhole "faces" sharing its centre (front, right, left, down, up and back, 90 degrees each plus a margin of
a few pixels, so that bilinear sampling never crosses into the next face). Every fisheye pixel is undistorted into
its exact viewing ray (:meth:`suittrack.geometry.camera.Cameras.rays`, OpenCV's fisheye model), assigned to the face
the ray leaves through, and looked up in that face's image with ``cv2.remap``: the faces are stacked into one atlas
image ``(6 N, N)`` so that a view is one remap. Only the faces that see some of the scene are rendered
(:meth:`FisheyeView.faces_seeing`); the others stay empty (background).

A face's focal length is ``oversample`` times the fisheye's (pixels per radian on its axis), so that the remap
samples the face image no coarser than the fisheye image anywhere inside the front face.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from suittrack.geometry.camera import Cameras

__all__ = ["FACE_AXES", "FisheyeView"]

# Rows: each face camera's x, y, z axes in the fisheye camera's frame (x_face = M @ x_cam), right-handed, image y
# kept "down" for the four faces around the axis.
FACE_AXES = np.array(
    [
        [[1, 0, 0], [0, 1, 0], [0, 0, 1]],  # front
        [[0, 0, -1], [0, 1, 0], [1, 0, 0]],  # right (+x)
        [[0, 0, 1], [0, 1, 0], [-1, 0, 0]],  # left (-x)
        [[1, 0, 0], [0, 0, -1], [0, 1, 0]],  # down (+y)
        [[1, 0, 0], [0, 0, 1], [0, -1, 0]],  # up (-y)
        [[-1, 0, 0], [0, 1, 0], [0, 0, -1]],  # back (-z)
    ],
    dtype=np.float64,
)

_MARGIN_PX = 2  # face pixels beyond 90 degrees on every side (bilinear sampling stays inside the face)


@dataclass
class FisheyeView:
    """The cube map of one fisheye camera and its per-pixel remap.

    Attributes:
        faces: the six face cameras (pinholes, ``N x N``, zero distortion) in the world.
        map_x, map_y: ``(H, W)`` float32 pixel coordinates of each fisheye pixel in the face atlas ``(6 N, N)``.
        face_of: ``(H, W)`` int8 face of each fisheye pixel.
        depth_scale: ``(H, W)`` float32: the fisheye camera's ``z`` of a point over its face camera's ``z``.
    """

    faces: Cameras
    map_x: np.ndarray
    map_y: np.ndarray
    face_of: np.ndarray
    depth_scale: np.ndarray

    @classmethod
    def build(cls, cameras: Cameras, i: int, oversample: float = 1.5) -> FisheyeView:
        """The cube map of camera ``i`` of ``cameras`` (a fisheye camera with zero skew)."""
        cam = cameras.select([i]).to(dtype=torch.float64)
        w, h = (int(s) for s in cam.sizes[0].tolist())
        f = oversample * float(cam.K[0, 0, 0].clamp(min=cam.K[0, 1, 1]))
        n = int(np.ceil(2 * f + 1 + 2 * _MARGIN_PX))
        c = (n - 1) / 2
        K = np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])
        R = cam.R[0].numpy()
        t = cam.t[0].numpy()
        rot = np.einsum("fij,jk->fik", FACE_AXES, R)
        rotvec = np.stack([cv2.Rodrigues(r)[0][:, 0] for r in rot])
        faces = Cameras.from_numpy(
            [f"{cam.names[0]}/face{k}" for k in range(6)],
            np.repeat(K[None], 6, 0),
            np.zeros((6, 5)),
            rotvec,
            FACE_AXES @ t,
            np.tile([n, n], (6, 1)),
            dtype=torch.float64,
        )
        faces.R = torch.as_tensor(rot)  # exactly M @ R, not through the Rodrigues vector
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pix = torch.as_tensor(np.stack([uu, vv], -1).reshape(1, -1, 2))
        ray = cam.rays(pix)[0].numpy()  # (H W, 3)
        face = np.argmax(ray @ FACE_AXES[:, 2].T, axis=1)  # the face each ray leaves through
        mx, my, scale = (np.empty(len(ray)) for _ in range(3))
        for k in range(6):
            sel = face == k
            p = ray[sel] @ FACE_AXES[k].T  # the ray in the face's frame, p_z >= 1/sqrt(3)
            mx[sel] = f * p[:, 0] / p[:, 2] + c
            my[sel] = f * p[:, 1] / p[:, 2] + c + k * n
            scale[sel] = ray[sel, 2] / p[:, 2]
        return cls(
            faces,
            mx.reshape(h, w).astype(np.float32),
            my.reshape(h, w).astype(np.float32),
            face.reshape(h, w).astype(np.int8),
            scale.reshape(h, w).astype(np.float32),
        )

    @property
    def face_size(self) -> int:
        """``N``, the side of every face image in pixels."""
        return int(self.faces.sizes[0, 0])

    def faces_seeing(self, points: np.ndarray, slack: float = 0.1) -> list[int]:
        """The faces whose frustum (widened by ``slack`` in ``tan`` units on every side) holds any of ``points``
        and whose pixels are used by this view.

        Args:
            points: ``(P, 3)`` world points (e.g. the vertices of the posed meshes).

        Returns:
            Face indices, increasing.
        """
        R, t = self.faces.R.numpy(), self.faces.t.numpy()
        local = np.einsum("fij,pj->fpi", R, np.asarray(points, float)) + t[:, None]  # (6, P, 3)
        z = local[..., 2]
        front = z > 1e-9
        safe = np.where(front, z, 1.0)
        inside = front & (np.abs(local[..., 0] / safe) <= 1 + slack) & (np.abs(local[..., 1] / safe) <= 1 + slack)
        used = np.bincount(self.face_of.ravel(), minlength=6) > 0
        return [k for k in range(6) if used[k] and inside[k].any()]

    def compose(
        self, renders: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fisheye image of rendered faces.

        Args:
            renders: face index -> grey ``(N, N)`` float32 (premultiplied by alpha), alpha ``(N, N)`` float32 in
                ``[0, 1]`` and depth ``(N, N)`` float32 along the face's axis (0: nothing); missing faces are empty.

        Returns:
            Premultiplied grey, alpha and depth (the fisheye camera's ``z``, 0 where nothing is seen) ``(H, W)``
            float32.
        """
        n = self.face_size
        atlas = np.zeros((3, 6 * n, n), np.float32)
        for k, (grey, alpha, depth) in renders.items():
            atlas[0, k * n : (k + 1) * n], atlas[1, k * n : (k + 1) * n], atlas[2, k * n : (k + 1) * n] = (
                grey,
                alpha,
                depth,
            )
        grey = cv2.remap(atlas[0], self.map_x, self.map_y, cv2.INTER_LINEAR, borderValue=0.0)
        alpha = cv2.remap(atlas[1], self.map_x, self.map_y, cv2.INTER_LINEAR, borderValue=0.0)
        depth = cv2.remap(atlas[2], self.map_x, self.map_y, cv2.INTER_NEAREST, borderValue=0.0) * self.depth_scale
        return grey, alpha, np.clip(depth, 0.0, None)
