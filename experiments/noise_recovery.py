"""Loss recovery: a frame of pure noise in every view, mid-sequence (issue 5's must-show).

    python -m experiments.noise_recovery --data DIR [--frames 50] [--out DIR] [--init gt|auto]

Copies the dataset folder ``--data`` (e.g. ``outputs/paper_walk/data``), replaces frame(s) ``--frames`` of every
camera by uniform noise, tracks it with ``suittrack-track``'s defaults (loss recovery on) and reports, for each
corrupted frame, whether it was marked lost, the initialisations tried, and how many frames after it the error
is back under ``--threshold`` mm. Writes ``table.md`` and ``metrics.json`` (the tracker's) under ``--out``
(default ``experiments/results/noise_recovery``).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from suittrack.apps.track import TrackApp, track_folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--frames", type=int, nargs="+", default=[50])
    ap.add_argument("--init", default="gt")
    ap.add_argument("--threshold", type=float, default=15.0)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "noise_recovery"))
    args = ap.parse_args()
    out = Path(args.out)
    data = out / "data"
    shutil.rmtree(data, ignore_errors=True)
    shutil.copytree(args.data, data)
    rng = np.random.default_rng(0)
    for t in args.frames:
        pngs = sorted(data.glob(f"frames/*/{t:06d}.png"))
        if not pngs:
            raise SystemExit(f"error: {args.data}: no frame {t}")
        for png in pngs:
            h, w = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).shape
            cv2.imwrite(str(png), rng.integers(0, 256, (h, w), dtype=np.uint8))
    m = track_folder(TrackApp(data, out / "track", init=args.init, video=False, progress=False))
    err, status = np.array(m["mpjpe_per_frame_mm"]), np.array(m["status"])
    lines = [
        f"# A frame of pure noise in every view: {data}",
        "",
        f"MPJPE {m['mpjpe_mm']:.2f} mm over {len(err)} frames, {m['frames_lost']} lost; recovered frames "
        f"{m['recovered_frames']}; initialisations: "
        + "; ".join(
            f"frame {e['frame']}: {'ok' if e['ok'] else 'failed'} ({e['reason'] or 'found'}, {e['seconds']} s)"
            for e in m["initialisations"]
        ),
        "",
        f"| noise frame | marked lost | frames until error < {args.threshold:.0f} mm | errors from t-1 to t+5 (mm) |",
        "|---|---|---|---|",
    ]
    for t in args.frames:
        after = [k for k in range(t + 1, len(err)) if err[k] < args.threshold]
        back = after[0] - t if after else None
        window = " ".join(f"{e:.1f}" for e in err[max(0, t - 1) : t + 6])
        lines.append(f"| {t} | {'yes' if status[t] else 'no'} | {back} | {window} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "metrics.json").write_text(
        json.dumps(
            {
                k: m[k]
                for k in (
                    "mpjpe_mm",
                    "frames_lost",
                    "recovered_frames",
                    "initialisations",
                    "status",
                    "mpjpe_per_frame_mm",
                )
            },
            indent=1,
        )
    )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
