"""``suittrack-acquire``: the suit model from one frame of a capture of the calibration pose (paper section 5.1;
``suittrack/configs/acquire.yaml``).

    suittrack-acquire data=DIR out=FILE.json [frame=N] [acquire.model.forward=[x,y,z]] [acquire.debias_passes=0]

Writes ``out`` (the model, ``suittrack-body/1``) and next to it ``<stem>_acquisition.npz`` (the 3-D crosses
``points (P, 3)``, their ``segment``, ``ring``, ``meridian`` labels, ``obs (P, V)``, ``residual (P, V)``, the
detector ``bias (P, V, 2)`` subtracted from each observation, ``links (L, 2)`` and the calibration ``pose``) and
``<stem>_wireframe.png`` (the recovered wireframe over the first view); with ground truth in the folder also
``<stem>_report.md`` and ``<stem>_report.json``. Every file is written under a temporary name and renamed when all
are complete, the model last.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from suittrack.acquire.pipeline import AcquireConfig, Acquisition
from suittrack.apps.options import plain_config
from suittrack.errors import SuitTrackError
from suittrack.files import atomic_files, os_error_line
from suittrack.hydra_app import hydra_entry
from suittrack.io.dataset import Sequence, load_sequence
from suittrack.io.output import check_output_file

__all__ = ["AcquireApp", "acquire_folder", "main"]

SUMMARY_KEYS = (
    "crosses_recovered",
    "recovered_fraction",
    "rmse_mm",
    "wrong_link_fraction",
    "joint_error_max_mm",
    "seconds",
)
"""The metrics of the printed summary, in its order."""


@dataclass
class AcquireApp:
    """What ``suittrack-acquire`` does: the keys of ``suittrack/configs/acquire.yaml``.

    Attributes:
        data: the capture folder; out: the model file to write; acquire: the acquisition's options; frame: the
        capture's frame to use; overwrite: replace an earlier model file; progress: report the stages on stderr.
    """

    data: str | os.PathLike
    out: str | os.PathLike
    acquire: AcquireConfig = field(default_factory=AcquireConfig)
    frame: int = 0
    overwrite: bool = False
    progress: bool = True

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping[str, Any]) -> AcquireApp:
        """From the app's config (``acquire.yaml``, resolved): the ``acquire`` section parsed.

        Raises:
            SuitTrackError: a required key missing (``data``, ``out``), or an unknown acquisition option.
        """
        plain = plain_config(cfg)
        return cls(
            data=str(plain["data"]),
            out=str(plain["out"]),
            acquire=AcquireConfig.from_dict(plain.get("acquire")),
            frame=int(plain.get("frame", 0)),
            overwrite=bool(plain.get("overwrite", False)),
            progress=bool(plain.get("progress", True)),
        )


def _capture(app: AcquireApp) -> tuple[Sequence, list[np.ndarray]]:
    """The capture folder and the images ``(H, W)`` of its frame ``app.frame``, one per view."""
    seq = load_sequence(app.data, require_body=False)
    boxes = [] if seq.body is None else [s.name for s in seq.body.suit.segments if s.shape.kind != "cylinder"]
    if boxes:
        raise SuitTrackError(
            f"data={app.data}: model acquisition fits the humanoid suit of tapered cylinders; the "
            f"capture's body.json has box segment(s) {boxes}"
        )
    if not 0 <= app.frame < seq.num_frames:
        raise SuitTrackError(f"frame={app.frame}: the capture has frames 0 to {seq.num_frames - 1}")
    return seq, [seq.read_view(v, app.frame) for v in range(seq.num_views)]


def _renderer(cfg: AcquireConfig, seq: Sequence, images: list[np.ndarray]) -> Any:
    """The bias correction's renderer: the factory named by ``acquire.debias_renderer`` (imported now, with its
    extra), or ``None`` without ``acquire.debias_passes``."""
    if not cfg.debias_passes:
        return None
    from suittrack.extras import resolve_object

    factory = resolve_object(
        cfg.debias_renderer,
        "acquire.debias_renderer",
        extra="synth",
        hint="or acquire.debias_passes=0 acquires without the bias correction",
    )
    return factory(seq.cameras, images, cfg.debias_blur_px)


def _has_report(seq: Sequence) -> bool:
    """Whether the capture has the ground truth of the acquisition's report (the true crosses)."""
    return seq.gt is not None and seq.body is not None and "crosses" in seq.gt


def _write_side_files(
    tmp: dict[str, Path], acq: Acquisition, seq: Sequence, images: list[np.ndarray], frame: int, seconds: float
) -> dict[str, Any]:
    """The acquisition's npz, wireframe and (:func:`_has_report`) report under their temporary names ``tmp``;
    returns the report's metrics (``{}`` without ground truth)."""
    import cv2

    from suittrack.eval.acquisition import draw_wireframe, evaluate_acquisition, report_markdown

    with open(tmp["npz"], "wb") as f:
        np.savez(
            f,
            points=acq.points,
            segment=acq.segment,
            ring=acq.ring,
            meridian=acq.meridian,
            obs=acq.obs,
            residual=acq.residual,
            bias=acq.bias,
            links=acq.links,
            pose=acq.pose,
            camera_names=np.array(seq.cameras.names),
        )
    cv2.imwrite(str(tmp["png"]), draw_wireframe(images[0], acq, seq.cameras, 0))
    metrics: dict[str, Any] = {}
    if _has_report(seq):
        assert seq.gt is not None and seq.body is not None
        metrics = evaluate_acquisition(
            acq, seq.body, seq.gt["pose"][frame], seq.gt["crosses"][frame], seq.gt["joints"][frame], seq.cameras
        )
        metrics["seconds"] = seconds
        metrics["info"] = acq.info
        tmp["md"].write_text(report_markdown(metrics, f"Model acquisition: {seq.path.name}"))
        tmp["json"].write_text(json.dumps(metrics, indent=1, default=float))
    return metrics


def acquire_folder(app: AcquireApp) -> dict[str, Any]:
    """Acquire the suit model from one frame of a capture folder and write it with its side files (module
    docstring). With ``acquire.debias_passes`` (the default) the acquisition's bias correction renders look-alike
    images of its model with the factory named by ``acquire.debias_renderer`` (by default the generator's
    ``synth.render.capture_renderer``, imported now: it needs the ``synth`` extra).

    Returns:
        The report's metrics (``{}`` without ground truth), plus ``seconds``.
    """
    from suittrack.acquire.pipeline import acquire
    from suittrack.body.model import save_body

    data = Path(app.data)
    out = check_output_file(app.out, "suittrack-body/", [data / "body.json", data / "calibration.toml"], app.overwrite)
    seq, images = _capture(app)
    start = time.perf_counter()
    renderer = _renderer(app.acquire, seq, images)
    acq = acquire(seq.cameras, images, app.acquire, progress=app.progress, renderer=renderer)
    seconds = time.perf_counter() - start
    stem = out.with_suffix("")
    files = {
        "npz": Path(f"{stem}_acquisition.npz"),
        "png": Path(f"{stem}_wireframe.png"),
        "md": Path(f"{stem}_report.md"),
        "json": Path(f"{stem}_report.json"),
    }
    if not _has_report(seq):
        del files["md"], files["json"]
    try:
        with atomic_files([out, *files.values()]) as tmps:  # the model renamed first: side files never stand alone
            metrics = _write_side_files({k: tmps[p] for k, p in files.items()}, acq, seq, images, app.frame, seconds)
            save_body(acq.model, tmps[out])
    except OSError as exc:
        raise SuitTrackError(f"out={out}: {os_error_line(exc.filename or out, exc)}") from None
    metrics.setdefault("seconds", seconds)
    return metrics


@hydra_entry("acquire")
def main(cfg: DictConfig) -> None:
    """``suittrack-acquire``: :func:`acquire_folder` with the app's config, and a one-line summary."""
    m = acquire_folder(AcquireApp.from_config(cfg))
    print(f"wrote {cfg.out}: " + ", ".join(f"{k}={m[k]:.3g}" for k in SUMMARY_KEYS if k in m))
