"""Pinhole cameras in the OpenCV convention, batched in torch.

Convention (DESIGN.md): ``x_cam = R @ X_world + t``; normalised ``(x/z, y/z)`` are distorted with the OpenCV
model ``(k1, k2, p1, p2, k3)`` and mapped to pixels by ``K``. Pixel ``(0, 0)`` is the centre of the top-left
pixel, as in ``cv2.projectPoints``. ``R`` is stored as a matrix; calibration files hold its Rodrigues vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch

from suittrack import compiled
from suittrack.compiled.camera import project_points, project_views
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotmat_to_rotvec, rotvec_to_rotmat

__all__ = ["Cameras", "distort", "look_at_rotation", "project_packed", "project_with_jacobian"]


def distort(xy: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """Apply OpenCV radial-tangential distortion to normalised image coordinates.

    Args:
        xy: ``(*, N, 2)`` normalised coordinates ``(x/z, y/z)``.
        dist: ``(*, 5)`` coefficients ``(k1, k2, p1, p2, k3)``; ``dist[..., i, None]`` must broadcast
            against ``xy[..., 0]`` (one row of coefficients per leading index of ``N``).

    Returns:
        ``(*, N, 2)`` distorted normalised coordinates.
    """
    k1, k2, p1, p2, k3 = (dist[..., i, None] for i in range(5))
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return torch.stack([xd, yd], dim=-1)


def look_at_rotation(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """World-to-camera rotation of an OpenCV camera at ``eye`` looking at ``target``.

    The camera's z axis points at the target, its y axis points down in the image (towards ``-up``).

    Args:
        eye: ``(3,)`` camera centre, world metres.
        target: ``(3,)`` point to look at.
        up: ``(3,)`` world up direction.

    Returns:
        ``(3, 3)`` rotation ``R`` with rows the camera axes in world coordinates.
    """
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise SuitTrackError("camera looks along the up direction: cannot define its image axes")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def project_with_jacobian(points: torch.Tensor, K: torch.Tensor, dist: torch.Tensor, R: torch.Tensor,
                          t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """OpenCV projection with its Jacobian, for camera parameters broadcast against the points.

    Args:
        points: ``(*, 3)`` world points.
        K: ``(*, 3, 3)``; dist: ``(*, 5)``; R: ``(*, 3, 3)``; t: ``(*, 3)`` (broadcastable to the points' ``*``).

    Returns:
        Pixels ``(*, 2)``, depths ``(*,)`` and ``d pixel / d X_world`` ``(*, 2, 3)``.
    """
    return _project(points, R[..., 0, :], R[..., 1, :], R[..., 2, :], t, K[..., 0, 0], K[..., 0, 1], K[..., 0, 2],
                    K[..., 1, 1], K[..., 1, 2], dist)


def project_packed(points: torch.Tensor, P: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`project_with_jacobian` with the cameras packed as by :meth:`Cameras._packed`.

    Args:
        points: ``(*, 3)`` world points; P: ``(*, 22)`` each point's camera (broadcast against the points).

    Returns:
        Pixels ``(*, 2)``, depths ``(*,)`` and ``d pixel / d X_world`` ``(*, 2, 3)``.
    """
    return _project(points, P[..., 0:3], P[..., 3:6], P[..., 6:9], P[..., 9:12], P[..., 12], P[..., 13], P[..., 14],
                    P[..., 15], P[..., 16], P[..., 17:22])


def _project(points: torch.Tensor, r0: torch.Tensor, r1: torch.Tensor, r2: torch.Tensor, t: torch.Tensor,
             fx: torch.Tensor, skew: torch.Tensor, cx: torch.Tensor, fy: torch.Tensor, cy: torch.Tensor,
             dist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`project_with_jacobian` from the rows ``r0, r1, r2 (*, 3)`` of ``R`` and the intrinsics as columns:
    every step an elementwise operation on ``(*)`` or ``(*, 3)`` (no small matrix products, no reductions)."""
    px, py, pz = points.unbind(-1)
    cam = [torch.addcmul(torch.addcmul(torch.addcmul(t[..., i], r[..., 0], px), r[..., 1], py), r[..., 2], pz)
           for i, r in enumerate((r0, r1, r2))]
    z = cam[2]
    iz = 1 / z
    x, y = cam[0] * iz, cam[1] * iz
    k1, k2, p1, p2, k3 = dist.unbind(-1)
    r2_ = x * x + y * y
    rad = 1 + r2_ * (k1 + r2_ * (k2 + r2_ * k3))
    drad = k1 + r2_ * (2 * k2 + 3 * k3 * r2_)
    xy = x * y
    xd = x * rad + 2 * p1 * xy + p2 * (r2_ + 2 * x * x)
    yd = y * rad + p1 * (r2_ + 2 * y * y) + 2 * p2 * xy
    pix = torch.stack([fx * xd + skew * yd + cx, fy * yd + cy], dim=-1)
    # d(xd, yd) / d(x, y)
    a = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
    b = 2 * xy * drad + 2 * p1 * x + 2 * p2 * y
    d = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
    j00, j01, j10, j11 = fx * a + skew * b, fx * b + skew * d, fy * b, fy * d
    # d (x, y) / d xyz_cam = [[1/z, 0, -x/z], [0, 1/z, -y/z]], then d xyz_cam / d X = R
    rows = []
    for u, w in ((j00, j01), (j10, j11)):
        cu, cw, cz = u * iz, w * iz, -(u * x + w * y) * iz
        rows.append(torch.addcmul(torch.addcmul(cu[..., None] * r0, cw[..., None], r1), cz[..., None], r2))
    return pix, z, torch.stack(rows, dim=-2)


@dataclass
class Cameras:
    """A rig of ``V`` pinhole cameras.

    Attributes:
        names: ``V`` camera names.
        K: ``(V, 3, 3)`` intrinsics.
        dist: ``(V, 5)`` distortion ``(k1, k2, p1, p2, k3)``.
        R: ``(V, 3, 3)`` world-to-camera rotations.
        t: ``(V, 3)`` world-to-camera translations, metres.
        sizes: ``(V, 2)`` image sizes ``(width, height)`` in pixels (int64).
    """

    names: list[str]
    K: torch.Tensor
    dist: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    sizes: torch.Tensor
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = len(self.names)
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
    ) -> "Cameras":
        """Build from arrays with Rodrigues rotation vectors ``rotvec: (V, 3)``."""
        rv = torch.as_tensor(np.asarray(rotvec, float), dtype=torch.float64)
        return cls(
            names=list(names),
            K=torch.as_tensor(np.asarray(K, float), dtype=dtype),
            dist=torch.as_tensor(np.asarray(dist, float), dtype=dtype),
            R=rotvec_to_rotmat(rv).to(dtype),
            t=torch.as_tensor(np.asarray(t, float), dtype=dtype),
            sizes=torch.as_tensor(np.asarray(sizes), dtype=torch.int64),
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

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> "Cameras":
        """Copy to a device and/or floating dtype (sizes stay int64)."""
        conv = lambda x: x.to(device=device, dtype=dtype)  # noqa: E731
        return Cameras(self.names, conv(self.K), conv(self.dist), conv(self.R), conv(self.t),
                       self.sizes.to(device=device), dict(self.metadata))

    def select(self, index: Sequence[int]) -> "Cameras":
        """The sub-rig of the cameras at ``index``."""
        idx = torch.as_tensor(list(index), dtype=torch.long)
        return Cameras([self.names[i] for i in idx.tolist()], self.K[idx], self.dist[idx], self.R[idx],
                       self.t[idx], self.sizes[idx], dict(self.metadata))

    def rescaled(self, image_size: Sequence[int]) -> "Cameras":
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
        return Cameras(list(self.names), K, self.dist.clone(), self.R.clone(), self.t.clone(),
                       new.expand(len(self), 2).clone(), dict(self.metadata))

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
            xyz: ``(*, V, N, 3)``, ``z > 0`` in front of the camera.

        Returns:
            ``(*, V, N, 2)`` pixel coordinates ``(u, v)``.
        """
        xy = xyz[..., :2] / xyz[..., 2:3]
        xy = distort(xy, self.dist)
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
        return project_with_jacobian(points[..., None, :, :], self.K[:, None], self.dist[:, None], self.R[:, None], self.t[:, None])

    def project_sites(self, points: torch.Tensor, view: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Like :meth:`project_with_jacobian` for points that each belong to one view.

        Args:
            points: ``(M, 3)`` world metres; view: ``(M,)`` long camera index of each point.

        Returns:
            Pixels ``(M, 2)``, depths ``(M,)``, ``d pixel / d X_world`` ``(M, 2, 3)``.
        """
        if points.dtype == self.R.dtype and compiled.active(points, self.R, self.K, self.dist, self.t):
            return project_points(self._packed(), points, view)  # type: ignore[return-value]
        return project_packed(points, self._packed().index_select(0, view))  # one gather of every parameter

    def _packed(self) -> torch.Tensor:
        """``(V, 22)``: the rows of ``R``, ``t``, ``fx, skew, cx, fy, cy`` and ``dist`` of every camera."""
        K = self.K
        return torch.cat([self.R.reshape(-1, 9), self.t, K[:, 0, 0:3], K[:, 1, 1:3], self.dist], dim=1)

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
    ) -> "Cameras":
        """``n`` cameras equally spaced on a horizontal circle, all aimed at ``target``.

        Args:
            n: number of cameras (>= 1).
            radius: circle radius about the vertical through ``target``, metres.
            height: camera height above the floor (world z), metres; a list gives the heights of cameras
                ``0, 1, ...`` in turn, cycled (``[0.6, 2.2]``: alternately low and high).
            target: ``(3,)`` aim point, world metres.
            image_size: ``(width, height)`` pixels.
            hfov_deg: horizontal field of view, degrees (sets ``fx = fy``) unless ``fx`` is given.
            azimuth0_deg: azimuth of the first camera, degrees from +x towards +y.
            names: camera names; default ``cam0 .. cam{n-1}``.
            fx, fy: focal lengths in pixels (``fy`` defaults to ``fx``); they override ``hfov_deg``. The
                principal point is the image centre, ``((w - 1) / 2, (h - 1) / 2)``.
        """
        if n < 1 or radius <= 0:
            raise SuitTrackError(f"rig: expected n >= 1 cameras and radius > 0, got n={n}, radius={radius}")
        w, h = int(image_size[0]), int(image_size[1])
        f = 0.5 * w / math.tan(math.radians(hfov_deg) / 2) if fx is None else float(fx)
        f_y = f if fy is None else float(fy)
        if not (f > 0 and f_y > 0):
            raise SuitTrackError(f"rig: focal lengths must be > 0 pixels, got fx={f}, fy={f_y}")
        K = np.array([[f, 0, (w - 1) / 2], [0, f_y, (h - 1) / 2], [0, 0, 1]])
        target = np.asarray(target, float)
        heights = np.atleast_1d(np.asarray(height, float))
        if heights.ndim != 1 or len(heights) == 0:
            raise SuitTrackError(f"rig.height: expected a number or a list of numbers, got {height!r}")
        rotvecs, ts = [], []
        for i in range(n):
            az = math.radians(azimuth0_deg) + 2 * math.pi * i / n
            eye = np.array([target[0] + radius * math.cos(az), target[1] + radius * math.sin(az), heights[i % len(heights)]])
            R = look_at_rotation(eye, target)
            rv = rotmat_to_rotvec(torch.as_tensor(R, dtype=torch.float64)).numpy()
            rotvecs.append(rv)
            ts.append(-R @ eye)
        names = list(names) if names is not None else [f"cam{i}" for i in range(n)]
        return Cameras.from_numpy(names, np.repeat(K[None], n, 0), np.zeros((n, 5)), np.array(rotvecs),
                                  np.array(ts), np.tile([w, h], (n, 1)))
