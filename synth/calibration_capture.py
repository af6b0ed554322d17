"""A calibration capture rendered with its truth: a board waved through the volume of a rig
(``suittrack-synth board=charuco motion=board_wave rig=ring5 out=...``), the input of ``suittrack-calibrate``.

Folder (written atomically, as every dataset of the generator, :func:`suittrack.io.output.write_folder`)::

    videos/<camera>.mp4        one H.264 video per camera (out_format=video, the default here), or
    frames/<camera>/NNNNNN.png (out_format=png)
    gt_calibration.toml        the true rig (not named calibration.toml: the capture is what is to be calibrated)
    gt_board.npz               pose (T, 4, 4) board to world, corners (T, V, N, 2) the true pixels of every corner,
                               in_view (T, V, N) bool (in the image and on the printed face's side), fps
    meta.json                  the resolved config, the board, floor_frames and the origin.offset that makes
                               suittrack-calibrate's world the rig's (origin.frame = the first floor frame)
"""

from __future__ import annotations

import datetime
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

import suittrack
from suittrack.calibrate.board import Board
from suittrack.geometry.calibration import save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.output import write_folder
from synth.board_render import BoardRenderer
from synth.writer import FrameSink

__all__ = ["board_corners_in_views", "write_board_capture"]


def board_corners_in_views(board: Board, cameras: Cameras, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The true pixels of every board corner in every view.

    Args:
        board: the board; cameras: the rig; poses: ``(T, 4, 4)`` board to world.

    Returns:
        ``corners (T, V, N, 2)`` pixels and ``in_view (T, V, N)``: in front of the camera, inside its image, and the
        printed face turned towards it.
    """
    obj = torch.as_tensor(board.object_points)
    P = torch.as_tensor(np.asarray(poses, float))
    world = obj @ P[:, :3, :3].transpose(1, 2) + P[:, None, :3, 3]  # (T, N, 3)
    cams = cameras.to(dtype=torch.float64)
    pix, depth = cams.project(world)  # (T, V, N, 2), (T, V, N)
    normal = -P[:, :3, 2]  # out of the printed face, (T, 3)
    to_cam = cams.centers[None, :, None, :] - world[:, None]  # (T, V, N, 3)
    facing = (to_cam * normal[:, None, None, :]).sum(-1) > 0
    inside = cams.in_image(pix) & (depth > 0) & facing
    return pix.numpy(), inside.numpy()


def write_board_capture(
    out: str | os.PathLike,
    board: Board,
    cameras: Cameras,
    renderer: BoardRenderer,
    poses: np.ndarray,
    fps: float,
    meta: dict[str, Any],
    overwrite: bool = False,
    progress: bool = True,
    inputs: Sequence[str | os.PathLike] = (),
    out_format: str = "video",
    video_crf: int = 18,
    floor_frames: int = 0,
    origin_offset: Sequence[float] = (0, 0, 0),
) -> Path:
    """Render the board at ``poses (T, 4, 4)`` in every camera and write the capture folder (module docstring).

    Args:
        out: the folder; board, cameras, renderer: what is rendered; fps: the videos' frame rate.
        meta: provenance for ``meta.json``; overwrite, inputs: as :func:`suittrack.io.output.write_folder`.
        out_format: ``video`` or ``png``; video_crf: H.264 constant rate factor.
        floor_frames: the last frames in which the board lies on the floor; origin_offset: its origin's world
            position there (recorded for ``suittrack-calibrate origin.offset``).

    Returns:
        The folder.
    """
    poses = np.asarray(poses, float)
    T = len(poses)
    with write_folder(out, "synth", inputs, overwrite) as tmp:
        save_calibration(cameras, tmp / "gt_calibration.toml", metadata={"generator": "suittrack-synth"})
        with FrameSink(tmp, cameras, out_format, fps, video_crf) as sink:
            for t in tqdm(
                range(T), desc=f"rendering {Path(out).name}", unit="frame", disable=not progress, leave=False
            ):
                for v, image in enumerate(renderer.render(poses[t], t)):
                    sink.put(v, t, image)
        corners, in_view = board_corners_in_views(board, cameras, poses)
        np.savez_compressed(
            tmp / "gt_board.npz",
            pose=poses,
            corners=corners,
            in_view=in_view,
            fps=np.float64(fps),
            camera_names=np.array(cameras.names),
        )
        origin = {"frame": T - floor_frames if floor_frames else None, "offset": [float(v) for v in origin_offset]}
        meta = {
            "package": "suittrack",
            "version": suittrack.__version__,
            "kind": "calibration capture",
            "out_format": out_format,
            "frames": T,
            "fps": float(fps),
            "cameras": cameras.names,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "board": board.as_dict(),
            "floor_frames": int(floor_frames),
            "origin": origin,
            **meta,
        }
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, default=str))
    return Path(out)
