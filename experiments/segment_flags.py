"""How well the tracker's per-segment status flags segments that are off, against the ground truth.

    python -m experiments.segment_flags DATA [DATA ...] [--tracker '{"coarse": {"angle_deg": 30}}']

Tracks each dataset folder from its true first pose (no recovery; with the lost-limb re-find) and, per segment and
frame, compares the status with the segment's error: the mean distance of its grid points (the tracker's curve
samples) from where the true pose puts them. A segment-frame is *off* at 30 mm or more and *on* under 10 mm. Prints,
per folder, how many off segment-frames the segment status flags lost (and how many the frame status alone would), and
how many on segment-frames it flags (false alarms), in total and per segment; then the frames (issue 15's loss
detection): of those whose MPJPE is over 50 mm, how many are flagged (the frame lost or a segment lost), and of those
under 10 mm, how many are (false alarms); with several folders, the totals.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from suittrack.io.dataset import Sequence, load_sequence
from suittrack.sequence import track_sequence
from suittrack.track import Tracker, TrackerConfig, TrackResult
from suittrack.track.sites import curve_samples
from suittrack.track.types import SEGMENT_LOST, SEGMENT_SLIPPED, STATUS_LOST

OFF_MM, ON_MM = 30.0, 10.0
FRAME_OFF_MM, FRAME_ON_MM = 50.0, 10.0


def segment_errors_mm(seq: Sequence, pose: torch.Tensor) -> np.ndarray:
    """``(T, S)`` mean distance of each segment's curve samples from their true positions, mm (``pose (T, D)``)."""
    sk = seq.body.skeleton
    cv = curve_samples(seq.body.suit, TrackerConfig())
    seg, local = torch.as_tensor(cv["segment"]), torch.as_tensor(cv["local"])

    def points(p: torch.Tensor) -> torch.Tensor:
        F = sk.segment_transforms(p.double())
        return (F[:, seg, :3, :3] @ local[..., None])[..., 0] + F[:, seg, :3, 3]

    err = (points(pose) - points(torch.as_tensor(seq.gt["pose"]))).norm(dim=-1)  # (T, N)
    return torch.stack([err[:, seg == s].mean(1) for s in range(len(sk.segments))], 1).numpy() * 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", nargs="+")
    ap.add_argument("--tracker", default="{}", help="tracker options as JSON (default: the defaults)")
    ap.add_argument("--dump", help="write each folder's per-frame figures to DUMP/<folder name>.npz")
    args = ap.parse_args()
    totals = np.zeros(4, np.int64)  # frames off, off flagged, on, on flagged
    for path in args.data:
        seq = load_sequence(path)
        images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]
        tracker = Tracker(seq.body, seq.cameras, json.loads(args.tracker))
        frames = ((images[:, t], None) for t in range(seq.num_frames))  # with the lost-limb re-find
        result = track_sequence(tracker, frames, torch.as_tensor(seq.gt["pose"][:1]).float()).result
        E = segment_errors_mm(seq, result.pose[0])
        flagged = np.isin(result.segment_status[0].numpy(), [SEGMENT_LOST, SEGMENT_SLIPPED])
        frame_lost = np.repeat((result.status[0].numpy() == STATUS_LOST)[:, None], E.shape[1], 1)
        off, on = E >= OFF_MM, E < ON_MM
        print(
            f"{path}: {seq.num_frames} frames ({int(frame_lost[:, 0].sum())} lost); segment-frames off {off.sum()}, "
            f"on {on.sum()}; off flagged {(off & flagged).sum()} (frame status alone {(off & frame_lost).sum()}); "
            f"on flagged {(on & flagged).sum()}; flagged in between {(flagged & ~off & ~on).sum()}"
        )
        counts = frame_counts(seq, result.pose[0], flagged.any(1) | frame_lost[:, 0])
        J = joint_errors_mm(seq, result.pose[0])
        worst = int(J.mean(0).argmax())
        print(
            f"  MPJPE {J.mean():.2f} mm (worst frame {J.mean(1).max():.1f}); worst joint "
            f"{seq.gt['joint_names'][worst]} {J[:, worst].mean():.1f} mm on average"
        )
        if args.dump:
            _dump(Path(args.dump) / f"{_dump_name(path, args.data)}.npz", seq, result, E)
        totals += counts
        print(f"  frames: {_frames_line(counts)}")
        for i, s in enumerate(seq.body.skeleton.segments):
            print(
                f"  {s.name:11s} off {off[:, i].sum():3d}  flagged off {(off & flagged)[:, i].sum():3d}  "
                f"flagged on {(on & flagged)[:, i].sum():3d}"
            )
    if len(args.data) > 1:
        print(f"all {len(args.data)} folders: {_frames_line(totals)}")


def frame_counts(seq: Sequence, pose: torch.Tensor, flagged: np.ndarray) -> np.ndarray:
    """Frames over :data:`FRAME_OFF_MM` MPJPE, those of them ``flagged (T,)``, frames under :data:`FRAME_ON_MM`, those
    of them flagged: ``(4,)`` (``pose (T, D)``)."""
    mpjpe = joint_errors_mm(seq, pose).mean(-1)
    off, on = mpjpe > FRAME_OFF_MM, mpjpe < FRAME_ON_MM
    return np.array([off.sum(), (off & flagged).sum(), on.sum(), (on & flagged).sum()])


def joint_errors_mm(seq: Sequence, pose: torch.Tensor) -> np.ndarray:
    """``(T, J)`` each joint's distance from the truth, mm (``pose (T, D)``)."""
    joints = seq.body.skeleton.point_positions(pose.double()).numpy()
    return np.linalg.norm(joints - seq.gt["joints"], axis=-1) * 1000


def _dump_name(path: str, paths: list[str]) -> str:
    """The folder's name, or with its parents' where another folder of ``paths`` has the same name
    (``runs/clean/data``, ``runs/blur2/data``: ``clean_data``, ``blur2_data``)."""
    parts = Path(path).absolute().parts
    others = [Path(p).absolute().parts for p in paths if Path(p).absolute().parts != parts]
    k = 1
    while k < len(parts) and any(o[-k:] == parts[-k:] for o in others):
        k += 1
    return "_".join(parts[-k:])


def _dump(out: Path, seq: Sequence, result: TrackResult, seg_err: np.ndarray) -> None:
    """The per-frame figures of one folder: MPJPE and each joint's error, the tracker's statistics and status, each
    segment's error."""
    out.parent.mkdir(parents=True, exist_ok=True)
    joint_error = joint_errors_mm(seq, result.pose[0])
    np.savez(
        out,
        mpjpe=joint_error.mean(-1),
        joint_error=joint_error,
        residual=result.residual[0].numpy(),
        good_fraction=result.good_fraction[0].numpy(),
        status=result.status[0].numpy(),
        segment_status=result.segment_status[0].numpy(),
        segment_good_fraction=result.segment_good_fraction[0].numpy(),
        segment_error=seg_err,
    )


def _frames_line(c: np.ndarray) -> str:
    pct = lambda k, n: f"{100 * k / n:.1f} %" if n else "-"  # noqa: E731
    return (
        f"over {FRAME_OFF_MM:.0f} mm {c[0]}, flagged {c[1]} ({pct(c[1], c[0])}); under {FRAME_ON_MM:.0f} mm {c[2]}, "
        f"flagged {c[3]} ({pct(c[3], c[2])})"
    )


if __name__ == "__main__":
    main()
