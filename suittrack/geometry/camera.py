"""Pinhole and fisheye cameras in the OpenCV convention, batched in torch.

Convention (DESIGN.md): ``x_cam = R @ X_world + t``; for a pinhole camera the normalised ``(x/z, y/z)`` are
distorted with the OpenCV model ``(k1, k2, p1, p2, k3)``, for a fisheye camera (``Cameras.fisheye``) the point is
distorted with OpenCV's fisheye model (Kannala-Brandt, ``(k1, k2, k3, k4)``: :mod:`suittrack.geometry.fisheye`);
either is mapped to pixels by ``K``. Pixel ``(0, 0)`` is the centre of the top-left pixel, as in
``cv2.projectPoints`` and ``cv2.fisheye.projectPoints``. ``R`` is stored as a matrix; calibration files hold its
Rodrigues vector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from suittrack import compiled
from suittrack.compiled.camera import project_points, project_views
from suittrack.errors import SuitTrackError
from suittrack.geometry.fisheye import fisheye_distort, fisheye_rays
from suittrack.geometry.projection import distort, pinhole_rays, project_packed, project_with_jacobian
from suittrack.geometry.ring import look_at_rotation, ring_distortion, ring_intrinsics, ring_poses
from suittrack.geometry.se3 import rotmat_to_rotvec, rotvec_to_rotmat

__all__ = ["Cameras", "distort", "look_at_rotation", "project_packed", "project_with_jacobian"]


@dataclass
class Cameras:
    """A rig of ``V`` cameras, each a pinhole with OpenCV's distortion or a fisheye lens.

    Attributes:
        names: ``V`` camera names.
        K: ``(V, 3, 3)`` intrinsics.
        dist: ``(V, 5)`` distortion: ``(k1, k2, p1, p2, k3)`` of a pinhole camera, ``(k1, k2, k3, k4, 0)`` of a
            fisheye camera (OpenCV's fisheye model).
        R: ``(V, 3, 3)`` world-to-camera rotations.
        t: ``(V, 3)`` world-to-camera translations, metres.
        sizes: ``(V, 2)`` image sizes ``(width, height)`` in pixels (int64).
        metadata: the calibration file's ``[metadata]``.
        fisheye: ``(V,)`` bool, the cameras with a fisheye lens (default, or an empty tensor: none).
    """

    names: list[str]
    K: torch.Tensor
    dist: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    sizes: torch.Tensor
    metadata: dict = field(default_factory=dict)
    fisheye: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.bool))

    def __post_init__(self) -> None:
        v = len(self.names)
        if self.fisheye.numel() == 0:
            self.fisheye = torch.zeros(v, dtype=torch.bool, device=self.K.device)
        self.fisheye = torch.as_tensor(self.fisheye, dtype=torch.bool, device=self.K.device)
        if tuple(self.fisheye.shape) != (v,):
            raise SuitTrackError(f"Cameras.fisheye: expected shape {(v,)}, got {tuple(self.fisheye.shape)}")
        expected = {"K": (v, 3, 3), "dist": (v, 5), "R": (v, 3, 3), "t": (v, 3), "sizes": (v, 2)}
        for name, shape in expected.items():
            if tuple(getattr(self, name).shape) != shape:
                raise SuitTrackError(f"Cameras.{name}: expected shape {shape}, got {tuple(getattr(self, name).shape)}")
        if len(set(self.names)) != v:
            raise SuitTrackError(f"camera names must be unique, got {self.names}")

    @classmethod
    def from_numpy(
        cls,
        names: Sequence[str],
        K: np.ndarray,
        dist: np.ndarray,
        rotvec: np.ndarray,
        t: np.ndarray,
        sizes: np.ndarray,
        dtype: torch.dtype = torch.float32,
        fisheye: np.ndarray | Sequence[bool] | None = None,
    ) -> Cameras:
        """Build from arrays with Rodrigues rotation vectors ``rotvec: (V, 3)`` (``fisheye: (V,)`` bool, default
        none; a fisheye camera's ``dist`` row is ``(k1, k2, k3, k4, 0)``)."""
        rv = torch.as_tensor(np.asarray(rotvec, float), dtype=torch.float64)
        return cls(
            names=list(names),
            K=torch.as_tensor(np.asarray(K, float), dtype=dtype),
            dist=torch.as_tensor(np.asarray(dist, float), dtype=dtype),
            R=rotvec_to_rotmat(rv).to(dtype),
            t=torch.as_tensor(np.asarray(t, float), dtype=dtype),
            sizes=torch.as_tensor(np.asarray(sizes), dtype=torch.int64),
            fisheye=torch.as_tensor(np.zeros(len(names), bool) if fisheye is None else np.asarray(fisheye, bool)),
        )

    def __len__(self) -> int:
        return len(self.names)

    @property
    def rotvec(self) -> torch.Tensor:
        """``(V, 3)`` Rodrigues vectors of ``R``."""
        return rotmat_to_rotvec(self.R.double()).to(self.R.dtype)

    @property
    def centers(self) -> torch.Tensor:
        """``(V, 3)`` camera centres in world coordinates, ``-R^T t``."""
        return -(self.R.transpose(-1, -2) @ self.t[..., None])[..., 0]

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> Cameras:
        """Copy to a device and/or floating dtype (sizes stay int64)."""
        conv = lambda x: x.to(device=device, dtype=dtype)  # noqa: E731
        return Cameras(
            self.names,
            conv(self.K),
            conv(self.dist),
            conv(self.R),
            conv(self.t),
            self.sizes.to(device=device),
            dict(self.metadata),
            self.fisheye.to(device=device),
        )

    def select(self, index: Sequence[int]) -> Cameras:
        """The sub-rig of the cameras at ``index``."""
        idx = torch.as_tensor(list(index), dtype=torch.long)
        return Cameras(
            [self.names[i] for i in idx.tolist()],
            self.K[idx],
            self.dist[idx],
            self.R[idx],
            self.t[idx],
            self.sizes[idx],
            dict(self.metadata),
            self.fisheye[idx.to(self.fisheye.device)],
        )

    def rescaled(self, image_size: Sequence[int]) -> Cameras:
        """The same rig at another image size ``(width, height)``: ``K`` is scaled about pixel centres.

        A pixel centre ``u`` maps to ``(u + 0.5) * s - 0.5``, so the principal point moves accordingly.
        """
        if len(image_size) != 2 or min(int(s) for s in image_size) <= 0:
            raise SuitTrackError(f"image_size: expected [width, height] of positive integers, got {list(image_size)}")
        new = torch.tensor([int(image_size[0]), int(image_size[1])], dtype=torch.int64)
        scale = new.to(self.K.dtype) / self.sizes.to(self.K.dtype)  # (V, 2)
        K = self.K.clone()
        K[:, 0, 0] *= scale[:, 0]
        K[:, 0, 1] *= scale[:, 0]
        K[:, 1, 1] *= scale[:, 1]
        K[:, 0, 2] = (K[:, 0, 2] + 0.5) * scale[:, 0] - 0.5
        K[:, 1, 2] = (K[:, 1, 2] + 0.5) * scale[:, 1] - 0.5
        return Cameras(
            list(self.names),
            K,
            self.dist.clone(),
            self.R.clone(),
            self.t.clone(),
            new.expand(len(self), 2).clone(),
            dict(self.metadata),
            self.fisheye.clone(),
        )

    def world_to_camera(self, points: torch.Tensor) -> torch.Tensor:
        """Transform world points into every camera frame.

        Args:
            points: ``(*, N, 3)`` world metres.

        Returns:
            ``(*, V, N, 3)`` camera-frame coordinates.
        """
        pts = points[..., None, :, :]  # (*, 1, N, 3)
        return pts @ self.R.transpose(-1, -2) + self.t[:, None, :]

    def camera_to_pixels(self, xyz: torch.Tensor) -> torch.Tensor:
        """Project camera-frame points of each camera to its pixels (distortion included).

        Args:
            xyz: ``(*, V, N, 3)``, ``z > 0`` in front of a pinhole camera (a fisheye camera also sees ``z <= 0``
                where its lens reaches beyond 180 degrees).

        Returns:
            ``(*, V, N, 2)`` pixel coordinates ``(u, v)``.
        """
        xy = xyz[..., :2] / xyz[..., 2:3]
        xy = distort(xy, self.dist)
        if bool(self.fisheye.any()):
            wide = fisheye_distort(xyz, self.dist[:, None, :4])
            xy = torch.where(self.fisheye[:, None, None], wide, xy)
        K = self.K[:, None]  # (V, 1, 3, 3)
        u = K[..., 0, 0] * xy[..., 0] + K[..., 0, 1] * xy[..., 1] + K[..., 0, 2]
        v = K[..., 1, 1] * xy[..., 1] + K[..., 1, 2]
        return torch.stack([u, v], dim=-1)

    def project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Project world points into every view.

        Args:
            points: ``(*, N, 3)`` world metres.

        Returns:
            Pixels ``(*, V, N, 2)`` and depths ``z`` in each camera ``(*, V, N)``.
        """
        if points.dtype == self.R.dtype and compiled.active(points, self.R, self.K, self.dist, self.t):
            lead, n = points.shape[:-2], points.shape[-2]
            pix, z = project_views(self._packed(), points.reshape(-1, n, 3))
            return pix.reshape(*lead, len(self), n, 2), z.reshape(*lead, len(self), n)
        xyz = self.world_to_camera(points)
        return self.camera_to_pixels(xyz), xyz[..., 2]

    def project_with_jacobian(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Project world points and differentiate the pixels with respect to the points (the camera part of eq. 3).

        Args:
            points: ``(*, N, 3)`` world metres.

        Returns:
            Pixels ``(*, V, N, 2)``, depths ``(*, V, N)`` and ``d pixel / d X_world`` ``(*, V, N, 2, 3)``,
            lens distortion included.
        """
        return project_with_jacobian(
            points[..., None, :, :],
            self.K[:, None],
            self.dist[:, None],
            self.R[:, None],
            self.t[:, None],
            self.fisheye[:, None],
        )

    def project_sites(
        self, points: torch.Tensor, view: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Like :meth:`project_with_jacobian` for points that each belong to one view.

        Args:
            points: ``(M, 3)`` world metres; view: ``(M,)`` long camera index of each point.

        Returns:
            Pixels ``(M, 2)``, depths ``(M,)``, ``d pixel / d X_world`` ``(M, 2, 3)``.
        """
        if points.dtype == self.R.dtype and compiled.active(points, self.R, self.K, self.dist, self.t):
            pix, depth, jac = project_points(self._packed(), points, view)
            assert jac is not None  # jacobian=True (the default) always returns it
            return pix, depth, jac
        return project_packed(points, self._packed().index_select(0, view))  # one gather of every parameter

    def _packed(self) -> torch.Tensor:
        """``(V, 23)``: the rows of ``R``, ``t``, ``fx, skew, cx, fy, cy``, ``dist`` and the lens model (0 pinhole,
        1 fisheye) of every camera."""
        K = self.K
        return torch.cat(
            [self.R.reshape(-1, 9), self.t, K[:, 0, 0:3], K[:, 1, 1:3], self.dist, self.fisheye.to(K.dtype)[:, None]],
            dim=1,
        )

    def rays(self, pixels: torch.Tensor) -> torch.Tensor:
        """Undistort pixels into unit viewing rays in each camera's frame (the inverse of :meth:`camera_to_pixels`).

        Args:
            pixels: ``(*, V, N, 2)``.

        Returns:
            ``(*, V, N, 3)`` unit rays; ``ray[..., :2] / ray[..., 2:]`` are the undistorted normalised coordinates
            (as ``cv2.undistortPoints`` or ``cv2.fisheye.undistortPoints`` give).
        """
        K = self.K[:, None].to(pixels.dtype)  # (V, 1, 3, 3)
        yd = (pixels[..., 1] - K[..., 1, 2]) / K[..., 1, 1]
        xd = (pixels[..., 0] - K[..., 0, 2] - K[..., 0, 1] * yd) / K[..., 0, 0]
        xd = torch.stack([xd, yd], dim=-1)
        dist = self.dist[:, None].to(pixels.dtype)
        if not bool(self.fisheye.any()):
            return pinhole_rays(xd, dist)
        wide = fisheye_rays(xd, dist[..., :4])
        if bool(self.fisheye.all()):
            return wide
        return torch.where(self.fisheye[:, None, None], wide, pinhole_rays(xd, dist))

    def in_image(self, pixels: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        """Whether pixels lie inside each view's image, ``margin`` pixels from the border.

        Args:
            pixels: ``(*, V, N, 2)``.

        Returns:
            ``(*, V, N)`` bool.
        """
        size = self.sizes.to(pixels.dtype)[:, None, :]
        return ((pixels >= -0.5 + margin) & (pixels <= size - 0.5 - margin)).all(dim=-1)

    @staticmethod
    def ring(
        n: int,
        radius: float,
        height: float | Sequence[float],
        target: Sequence[float] = (0.0, 0.0, 1.0),
        image_size: Sequence[int] = (640, 480),
        hfov_deg: float = 60.0,
        azimuth0_deg: float = 0.0,
        names: Sequence[str] | None = None,
        fx: float | None = None,
        fy: float | None = None,
        lens: str = "pinhole",
        distortion: Sequence[float] | None = None,
    ) -> Cameras:
        """``n`` cameras equally spaced on a horizontal circle, all aimed at ``target``.

        Args:
            n: number of cameras (>= 1).
            radius: circle radius about the vertical through ``target``, metres.
            height: camera height above the floor (world z), metres; a list gives the heights of cameras
                ``0, 1, ...`` in turn, cycled (``[0.6, 2.2]``: alternately low and high).
            target: ``(3,)`` aim point, world metres.
            image_size: ``(width, height)`` pixels.
            hfov_deg: horizontal field of view, degrees (sets ``fx = fy``) unless ``fx`` is given; a fisheye lens
                may exceed 180 (its ``hfov_deg / 2`` from the axis lands on the image's left and right borders).
            azimuth0_deg: azimuth of the first camera, degrees from +x towards +y.
            names: camera names; default ``cam0 .. cam{n-1}``.
            fx, fy: focal lengths in pixels (``fy`` defaults to ``fx``); they override ``hfov_deg``. The
                principal point is the image centre, ``((w - 1) / 2, (h - 1) / 2)``.
            lens: ``pinhole`` (OpenCV's distortion) or ``fisheye`` (OpenCV's fisheye model).
            distortion: every camera's coefficients: up to 5 ``(k1, k2, p1, p2, k3)`` for a pinhole, 4
                ``(k1, k2, k3, k4)`` for a fisheye lens; default none.
        """
        if n < 1 or radius <= 0:
            raise SuitTrackError(f"rig: expected n >= 1 cameras and radius > 0, got n={n}, radius={radius}")
        w, h = int(image_size[0]), int(image_size[1])
        dist = ring_distortion(lens, distortion)
        K = ring_intrinsics(lens, dist, (w, h), hfov_deg, fx, fy)
        rotvecs, ts = ring_poses(n, radius, height, target, azimuth0_deg)
        names = list(names) if names is not None else [f"cam{i}" for i in range(n)]
        return Cameras.from_numpy(
            names,
            np.repeat(K[None], n, 0),
            np.tile(dist, (n, 1)),
            np.array(rotvecs),
            np.array(ts),
            np.tile([w, h], (n, 1)),
            fisheye=[lens == "fisheye"] * n,
        )
