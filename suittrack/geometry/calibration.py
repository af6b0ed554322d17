"""Calibration files in the anipose / Pose2Sim TOML schema.

One ``[cam_N]`` table per camera with ``name``, ``size = [w, h]``, ``matrix`` (3x3 K), ``distortions``
(``k1, k2, p1, p2, k3``), ``rotation`` (Rodrigues vector, world to camera), ``translation`` (metres) and
``fisheye = false``, plus a ``[metadata]`` table. A fisheye camera, as anipose writes it, has ``fisheye = true`` and
exactly 4 ``distortions`` (``k1, k2, k3, k4`` of OpenCV's fisheye model). Files we write load in
``aniposelib.cameras.CameraGroup.load``.
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
import torch

from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic
from suittrack.geometry.camera import Cameras
from suittrack.geometry.fisheye import fisheye_theta_d

__all__ = ["load_calibration", "save_calibration"]


def _numbers(path: Path, table: str, key: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    where = f"{path}: [{table}].{key}"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SuitTrackError(f"{where}: expected numbers of shape {list(shape)}, got {value!r}") from None
    if arr.shape != shape:
        raise SuitTrackError(f"{where}: expected shape {list(shape)}, got {list(arr.shape)}")
    if not np.isfinite(arr).all():
        raise SuitTrackError(f"{where}: expected finite numbers, got {value!r}")
    return arr


def _check_intrinsics(path: Path, table: str, K: np.ndarray, dist: np.ndarray, size: np.ndarray) -> None:
    """The camera model must be a pinhole camera: ``K`` upper-triangular with bottom row ``[0, 0, 1]`` and positive
    focal lengths, and a radial distortion that is monotonic over the image and scales no radius inside it by less
    than 1/2 or more than 2 (beyond that, undistortion folds the image or the file is wrong, e.g. ``k1 = 50``).
    The tangential terms (``p1, p2``) are small by construction and not judged."""
    where = f"{path}: [{table}]"
    if abs(K[1, 0]) > 1e-9 or abs(K[2, 0]) > 1e-9 or abs(K[2, 1]) > 1e-9 or abs(K[2, 2] - 1.0) > 1e-9:
        raise SuitTrackError(
            f"{where}.matrix: expected an upper-triangular K with bottom row [0, 0, 1], got {K.tolist()}"
        )
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise SuitTrackError(f"{where}.matrix: focal lengths must be positive, got {K[0, 0]}, {K[1, 1]}")
    k1, k2, _, _, k3 = dist
    if k1 == k2 == k3 == 0:
        return
    w, h = size
    corners = np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]])
    edge = float(np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1])))
    r = np.linspace(0.0, 2.0 * edge, 4001)[1:]  # undistorted radii, normalised image coordinates
    rd = r * (1 + k1 * r**2 + k2 * r**4 + k3 * r**6)
    inside = np.nonzero(rd >= edge)[0]
    reach = int(inside[0]) if len(inside) else len(r) - 1
    if len(inside) == 0 or (np.diff(rd[: reach + 1]) <= 0).any() or rd[reach] / r[reach] > 2.0:
        raise SuitTrackError(
            f"{where}.distortions: k1, k2, k3 = {k1:g}, {k2:g}, {k3:g} is not a plausible lens over "
            f"the {int(w)}x{int(h)} image (expected a radial distortion monotonic over the image "
            f"that scales no radius by less than 1/2 or more than 2)"
        )


def _check_fisheye(path: Path, table: str, K: np.ndarray, k: np.ndarray, size: np.ndarray) -> None:
    """A fisheye lens must map the angle from the axis to the image radius monotonically, from the centre out to
    the image's farthest corner (at most 180 degrees from the axis), scaling no angle there by less than 1/2 or more
    than 2 (``theta_d / theta``); the image corners are reached within that angle."""
    if not k.any():
        return
    w, h = size
    corners = np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]])
    edge = float(np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1])))
    theta = torch.linspace(0.0, math.pi, 4001, dtype=torch.float64)[1:]
    td = fisheye_theta_d(theta, torch.as_tensor(k, dtype=torch.float64))[0].numpy()
    inside = np.nonzero(td >= edge)[0]
    reach = int(inside[0]) if len(inside) else len(td) - 1
    ratio = td[: reach + 1] / theta[: reach + 1].numpy()
    if (np.diff(td[: reach + 1]) <= 0).any() or ratio.min() < 0.5 or ratio.max() > 2.0:
        raise SuitTrackError(
            f"{path}: [{table}].distortions: fisheye k1..k4 = {', '.join(f'{c:g}' for c in k)} is not a "
            f"plausible lens over the {int(w)}x{int(h)} image (expected theta_d(theta) increasing up "
            f"to the image corners, within 1/2 and 2 times theta)"
        )


def _distortions(path: Path, key: str, cam: dict, fisheye: bool) -> np.ndarray:
    """The ``(5,)`` dist row of a camera table: up to 5 pinhole coefficients, or exactly 4 fisheye ones."""
    raw = cam["distortions"]
    if fisheye:
        if not isinstance(raw, list) or len(raw) != 4:
            got = f"{len(raw)} numbers" if isinstance(raw, list) else repr(raw)
            raise SuitTrackError(
                f"{path}: [{key}].distortions: a fisheye camera (fisheye = true) has 4 coefficients "
                f"(k1, k2, k3, k4), got {got}"
            )
        return np.pad(_numbers(path, key, "distortions", raw, (4,)), (0, 1))
    if not isinstance(raw, list) or len(raw) > 5:
        raise SuitTrackError(f"{path}: [{key}].distortions: expected a list of up to 5 numbers (k1, k2, p1, p2, k3)")
    return np.pad(_numbers(path, key, "distortions", raw, (len(raw),)), (0, 5 - len(raw)))


def load_calibration(path: str | os.PathLike, dtype: torch.dtype = torch.float32) -> Cameras:
    """Read a rig from an anipose / Pose2Sim calibration TOML.

    Args:
        path: the ``.toml`` file.
        dtype: floating dtype of the returned tensors.

    Returns:
        :class:`Cameras` in file order (``cam_0, cam_1, ...`` sorted by their number).

    Raises:
        SuitTrackError: missing file, invalid TOML, a missing / malformed field, or a camera model that is not a
            pinhole camera (K not upper-triangular with bottom row [0, 0, 1], focal lengths not positive, an
            implausible distortion: :func:`_check_intrinsics`, :func:`_check_fisheye`; a fisheye camera whose
            ``distortions`` are not 4 numbers), named in the message.
    """
    path = Path(path)
    if not path.is_file():
        raise SuitTrackError(f"{path}: calibration file not found")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SuitTrackError(f"{path}: not valid TOML ({exc})") from None
    tables = [k for k, v in data.items() if k != "metadata" and isinstance(v, dict)]
    if not tables:
        raise SuitTrackError(f"{path}: no camera tables (expected [cam_0], [cam_1], ...)")

    names, Ks, dists, rvecs, ts, sizes, wide = [], [], [], [], [], [], []
    for key in sorted(tables, key=_camera_order):
        name, K, dist, rvec, tvec, size, fisheye = _read_camera(path, key, data[key])
        names.append(name)
        Ks.append(K)
        dists.append(dist)
        rvecs.append(rvec)
        ts.append(tvec)
        sizes.append(size)
        wide.append(fisheye)
    if len(set(names)) != len(names):
        raise SuitTrackError(f"{path}: camera names must be unique, got {names}")
    cams = Cameras.from_numpy(
        names, np.array(Ks), np.array(dists), np.array(rvecs), np.array(ts), np.array(sizes), dtype=dtype, fisheye=wide
    )
    cams.metadata = dict(data.get("metadata", {}))
    return cams


def _camera_order(key: str) -> tuple[float, str]:
    """Camera tables in the order of their number (``cam_2`` before ``cam_10``), unnumbered ones last."""
    tail = key.rsplit("_", 1)[-1]
    return (int(tail), key) if tail.isdigit() else (math.inf, key)


def _read_camera(
    path: Path, key: str, cam: dict[str, Any]
) -> tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """One camera table ``[key]``, checked: its name, ``K (3, 3)``, ``dist (5,)``, rotation vector ``(3,)``,
    translation ``(3,)``, ``size (2,)`` int64 and whether it is a fisheye camera."""
    for field in ("size", "matrix", "distortions", "rotation", "translation"):
        if field not in cam:
            raise SuitTrackError(f"{path}: [{key}] has no '{field}'")
    fisheye = cam.get("fisheye", False)
    if not isinstance(fisheye, bool):
        raise SuitTrackError(f"{path}: [{key}].fisheye: expected true or false, got {fisheye!r}")
    size = _numbers(path, key, "size", cam["size"], (2,))
    if (size <= 0).any() or (size != np.round(size)).any():
        raise SuitTrackError(f"{path}: [{key}].size: expected [width, height] positive integers, got {cam['size']}")
    K = _numbers(path, key, "matrix", cam["matrix"], (3, 3))
    dist = _distortions(path, key, cam, fisheye)
    _check_intrinsics(path, key, K, np.zeros(5) if fisheye else dist, size)
    if fisheye:
        _check_fisheye(path, key, K, dist[:4], size)
    rvec = _numbers(path, key, "rotation", cam["rotation"], (3,))
    tvec = _numbers(path, key, "translation", cam["translation"], (3,))
    return str(cam.get("name", key)), K, dist, rvec, tvec, size.astype(np.int64), fisheye


def save_calibration(cameras: Cameras, path: str | os.PathLike, metadata: dict | None = None) -> None:
    """Write a rig as an anipose / Pose2Sim calibration TOML (``[cam_0] ... [metadata]``).

    Args:
        cameras: the rig.
        path: output file; written to a temporary name first, then renamed.
        metadata: extra entries for the ``[metadata]`` table.
    """
    path = Path(path)
    doc: dict = {}
    rv = cameras.rotvec.double().cpu().numpy()
    fisheye = cameras.fisheye.tolist()
    for i, name in enumerate(cameras.names):
        doc[f"cam_{i}"] = {
            "name": name,
            "size": [int(s) for s in cameras.sizes[i].tolist()],
            "matrix": cameras.K[i].double().cpu().numpy().tolist(),
            "distortions": cameras.dist[i, : 4 if fisheye[i] else 5].double().cpu().numpy().tolist(),
            "rotation": rv[i].tolist(),
            "translation": cameras.t[i].double().cpu().numpy().tolist(),
            "fisheye": bool(fisheye[i]),
        }
    meta = {"adjusted": False, "error": 0.0}
    meta.update(cameras.metadata)
    meta.update(metadata or {})
    doc["metadata"] = meta
    write_text_atomic(path, tomli_w.dumps(doc))
