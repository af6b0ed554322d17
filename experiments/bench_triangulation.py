"""Triangulation against aniposelib: accuracy, reprojection error and speed on one fixed set of matched crosses,
and a check that aniposelib projects exactly as :class:`suittrack.geometry.camera.Cameras` does.

    python -m experiments.bench_triangulation [--data DIR ...] [--noise 0 8] [--repeats 5] [--threads N] [--out FILE]

Without ``--data`` one frame of the calibration pose is rendered on the ``ring6`` rig for every ``--noise``
sigma (grey levels) into a temporary folder. In each capture the crosses of every view are detected
(:func:`suittrack.acquire.crosses.detect_crosses`) and matched (:func:`suittrack.acquire.matching.reconstruct`);
its matched pixels ``rec.xy`` / ``rec.obs >= 0`` are then the one fixed input of every method:

* ``ours DLT``: :func:`undistort_normalized` per view + :func:`triangulate_dlt`;
* ``ours DLT + GN``: the same + :func:`refine_points` (5 Gauss-Newton iterations, distortion included);
* ``anipose triangulate``: ``CameraGroup.triangulate(points (C, N, 2), undistort=True)``, N-view DLT;
* ``anipose triangulate fast``: the same with ``fast=True``: the median of all two-view
  ``cv2.triangulatePoints`` results;
* ``anipose triangulate_optim``: ``CameraGroup.triangulate_optim(points (C, 1, N, 2))``, the DLT refined by
  ``scipy.optimize.least_squares`` on the reprojection error (soft-L1 loss of 15 px scale, ``ftol=1e-3``, no
  constraints; one frame, so its temporal smoothness term is empty).

aniposelib 0.8.0 imports ``jax`` at the top of ``CameraGroup.triangulate`` (both paths, ``fast=True`` too, which
then never uses it), and ``triangulate_optim`` starts from ``triangulate``. Where jax is not installed the
aniposelib methods run under :func:`numpy_jax`, a stand-in that maps ``jax.numpy`` to NumPy and ``jax.vmap`` to
a Python loop: the arithmetic is aniposelib's own, but the timing of ``anipose triangulate`` (default path) is then
that of a per-point loop, not of jax.

A third case re-projects the ground-truth crosses of the first capture's matches through a rig with lens
distortion (same observation pattern, sigma 0 and 0.5 px of pixel noise), so that the undistortion matters.

3-D errors are distances to the nearest ground-truth cross (``gt.npz`` ``crosses``), over the points that every
method puts within 10 mm of one (the same subset for all); reprojection errors are the mean over all
observations of all points, pixels, with our projection. Times are medians over ``--repeats`` runs after one
warm-up run; ``refine_points`` is torch: on a shared machine, torch's default of one thread per core can slow
it several times when another process holds a core (``--threads 1`` then). The markdown tables are printed and
written to ``experiments/results/triangulation/table.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import sys
import tempfile
import time
import types
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import torch

from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized

__all__ = [
    "numpy_jax",
    "render_capture",
    "matched_observations",
    "triangulators",
    "evaluate",
    "projection_agreement",
    "DISTORTION",
    "main",
]

RESULTS = Path(__file__).resolve().parent / "results" / "triangulation"
#: ``(k1, k2, p1, p2, k3)`` of the distorted rig (barrel, monotonic over the 640x480 / 50 degree image).
DISTORTION = (-0.28, 0.09, 0.0012, -0.0008, -0.012)
MAX_GT_DIST = 0.010  # m: a point this close to a ground-truth cross is evaluated


@contextlib.contextmanager
def numpy_jax() -> Iterator[str]:
    """Let aniposelib's ``CameraGroup.triangulate`` run where jax is not installed.

    If ``import jax`` works, nothing is changed. Otherwise, for the duration of the block, ``sys.modules``
    holds a minimal ``jax`` whose ``numpy`` is NumPy, ``vmap(f, in_axes)`` loops over the mapped axis and stacks
    the results, ``jit`` is the identity and ``config.update`` does nothing: exactly what
    ``CameraGroup.triangulate`` and its ``triangulate_simple`` use. The entries are removed on exit.

    Yields:
        ``"jax <version>"`` or ``"numpy shim"``: which backend the aniposelib calls inside the block use.
    """
    try:
        import jax
    except ImportError:
        jax = None
    if jax is not None:
        yield f"jax {jax.__version__}"
        return

    def vmap(f: Callable, in_axes: int | tuple | None = 0) -> Callable:
        def mapped(*args):
            axes = tuple(in_axes) if isinstance(in_axes, (tuple, list)) else (in_axes,) * len(args)
            n = next(np.shape(a)[ax] for a, ax in zip(args, axes) if ax is not None)
            return np.stack(
                [f(*(a if ax is None else np.take(a, i, axis=ax) for a, ax in zip(args, axes))) for i in range(n)]
            )

        return mapped

    shim = types.ModuleType("jax")
    shim.numpy = np
    shim.vmap = vmap
    shim.jit = lambda f, *a, **k: f
    shim.config = types.SimpleNamespace(update=lambda *a, **k: None)
    shim.__version__ = "numpy-shim"
    saved = {k: sys.modules.get(k) for k in ("jax", "jax.numpy")}
    sys.modules["jax"], sys.modules["jax.numpy"] = shim, np
    try:
        yield "numpy shim"
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def render_capture(out: Path, noise_sigma: float) -> Path:
    """Render one frame of the calibration pose on the ``ring6`` rig (as the tests do).

    Args:
        out: dataset folder to write (must not exist).
        noise_sigma: image noise, grey levels.

    Returns:
        The dataset folder.
    """
    from synth.generate import generate
    from tests.conftest import compose_synth

    cfg = compose_synth(
        [
            "motion=calibration",
            "rig=ring6",
            "frames=1",
            f"out={out}",
            "progress=false",
            f"render.noise_sigma={noise_sigma}",
        ]
    )
    return generate(cfg)


def matched_observations(folder: Path) -> tuple[Cameras, np.ndarray, np.ndarray, np.ndarray]:
    """Detect and match the crosses of frame 0 of a capture.

    Args:
        folder: dataset folder (``calibration.toml``, ``frames/``, ``gt.npz``).

    Returns:
        ``cameras`` (float64, ``V`` views), ``xy (P, V, 2)`` matched pixels (NaN where unobserved),
        ``mask (P, V)`` bool, and ``gt (C, 3)`` the ground-truth crosses of frame 0, world metres.
    """
    from suittrack.acquire.crosses import detect_crosses
    from suittrack.acquire.matching import reconstruct
    from suittrack.io.dataset import load_sequence

    seq = load_sequence(folder)
    if seq.gt is None or "crosses" not in seq.gt:
        raise SystemExit(f"{folder}: gt.npz with 'crosses' is needed for the 3-D errors")
    cams = load_calibration(Path(folder) / "calibration.toml", dtype=torch.float64)
    images = seq.read_frame(0)
    rec = reconstruct(cams, images, [detect_crosses(im) for im in images])
    return cams, rec.xy.copy(), rec.obs >= 0, np.asarray(seq.gt["crosses"][0], np.float64)


def _ours_dlt(cams: Cameras, xy: np.ndarray, mask: np.ndarray) -> np.ndarray:
    norm = np.full(xy.shape, np.nan)
    for v in range(len(cams)):
        norm[mask[:, v], v] = undistort_normalized(cams, v, xy[mask[:, v], v])
    return triangulate_dlt(cams, norm, mask)


def triangulators(cams: Cameras, cgroup) -> dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]]:
    """The compared methods, each ``(xy (P, V, 2) pixels NaN where unobserved, mask (P, V)) -> (P, 3)``.

    Args:
        cams: our rig; cgroup: the same rig as an ``aniposelib.cameras.CameraGroup``. The aniposelib methods
            must be called inside :func:`numpy_jax` where jax is not installed.
    """

    def anipose_points(xy: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return np.where(mask[..., None], xy, np.nan).transpose(1, 0, 2).copy()  # (C, N, 2)

    def optim(xy: np.ndarray, mask: np.ndarray) -> np.ndarray:
        p2 = anipose_points(xy, mask)[:, None]  # (C, 1 frame, N joints, 2)
        return cgroup.triangulate_optim(p2).reshape(-1, 3)

    return {
        "ours DLT": lambda xy, mask: _ours_dlt(cams, xy, mask),
        "ours DLT + GN": lambda xy, mask: refine_points(cams, _ours_dlt(cams, xy, mask), xy, mask)[0],
        "anipose triangulate": lambda xy, mask: cgroup.triangulate(anipose_points(xy, mask), undistort=True),
        "anipose triangulate fast": lambda xy, mask: cgroup.triangulate(
            anipose_points(xy, mask), undistort=True, fast=True
        ),
        "anipose triangulate_optim": optim,
    }


def _reprojection(cams: Cameras, X: np.ndarray, xy: np.ndarray, mask: np.ndarray) -> float:
    pix, _ = cams.project(torch.from_numpy(np.nan_to_num(X)))
    err = np.linalg.norm(pix.numpy().transpose(1, 0, 2) - xy, axis=-1)
    ok = mask & np.isfinite(X).all(axis=1)[:, None]
    return float(err[ok].mean())


def evaluate(
    cams: Cameras, methods: dict[str, Callable], xy: np.ndarray, mask: np.ndarray, gt: np.ndarray, repeats: int
) -> tuple[list[dict], int, int]:
    """Run every method on one set of observations and measure it.

    Args:
        cams: the rig; methods: from :func:`triangulators`; xy: ``(P, V, 2)`` pixels; mask: ``(P, V)``;
        gt: ``(C, 3)`` ground-truth crosses; repeats: timed runs per method (after one warm-up run).

    Returns:
        One row per method (``rmse_mm, median_mm, max_mm, reproj_px, delta_mm, ms, us_per_point``; ``delta_mm``:
        the largest distance over all points to the ``ours DLT + GN`` point), the number of points
        ``P`` and the size of the evaluated subset (within 10 mm of a ground-truth cross for every method).
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(gt)
    results, times = {}, {}
    for name, f in methods.items():
        results[name] = f(xy, mask)  # warm-up (numba compilation in aniposelib)
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(xy, mask)
            runs.append(time.perf_counter() - t0)
        times[name] = statistics.median(runs)
    dist = {}
    for name, X in results.items():
        d = np.full(len(X), np.inf)
        ok = np.isfinite(X).all(axis=1)
        d[ok] = tree.query(X[ok])[0]
        dist[name] = d
    keep = np.logical_and.reduce([d < MAX_GT_DIST for d in dist.values()])
    ref = results.get("ours DLT + GN", next(iter(results.values())))
    rows = []
    P = len(xy)
    for name, X in results.items():
        e = dist[name][keep] * 1e3
        rows.append(
            {
                "method": name,
                "rmse_mm": float(np.sqrt((e**2).mean())),
                "median_mm": float(np.median(e)),
                "max_mm": float(e.max()),
                "reproj_px": _reprojection(cams, X, xy, mask),
                "delta_mm": float(np.nanmax(np.linalg.norm(X - ref, axis=1))) * 1e3,
                "ms": times[name] * 1e3,
                "us_per_point": times[name] * 1e6 / P,
            }
        )
    return rows, P, int(keep.sum())


def projection_agreement(cams: Cameras, points: np.ndarray, folder: Path) -> float:
    """Save a rig with :func:`save_calibration`, load it in aniposelib, compare both projections.

    Args:
        cams: the rig (its own dtype is used for our projection); points: ``(N, 3)`` world metres;
        folder: where the calibration file is written.

    Returns:
        Max ``|CameraGroup.project(points) - Cameras.project(points)|`` over all views, points and axes, pixels.
    """
    from aniposelib.cameras import CameraGroup

    Path(folder).mkdir(parents=True, exist_ok=True)
    path = Path(folder) / "calibration.toml"
    save_calibration(cams, path)
    cgroup = CameraGroup.load(str(path))
    assert [c.get_name() for c in cgroup.cameras] == list(cams.names), "camera order differs"
    ours, _ = cams.project(torch.as_tensor(points, dtype=cams.K.dtype))
    return float(np.abs(cgroup.project(points) - ours.double().numpy()).max())


def _distorted(cams: Cameras) -> Cameras:
    out = cams.to(dtype=torch.float64)
    out.dist = torch.tensor(DISTORTION, dtype=torch.float64).expand(len(out), 5).clone()
    return out


def _table(rows: list[dict]) -> list[str]:
    lines = [
        "| method | RMSE mm | median mm | max mm | reproj px | max Δ to ours DLT + GN mm | time ms | µs / point |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['rmse_mm']:.4g} | {r['median_mm']:.4g} | {r['max_mm']:.4g} | "
            f"{r['reproj_px']:.4g} | {r['delta_mm']:.3g} | {r['ms']:.3g} | {r['us_per_point']:.3g} |"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    """Command line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="*", default=None, help="dataset folders (default: render one per --noise)")
    ap.add_argument("--noise", nargs="*", type=float, default=[0.0, 8.0], help="image noise sigmas, grey levels")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default)")
    ap.add_argument("--out", type=Path, default=RESULTS / "table.md")
    args = ap.parse_args(argv)
    if args.threads > 0:
        torch.set_num_threads(args.threads)

    import aniposelib
    from aniposelib.cameras import CameraGroup
    from numba.core.errors import NumbaWarning

    # aniposelib's numba object-mode fallbacks, the empty smoothness term of a one-frame triangulate_optim, and
    # all-NaN pairs of the fast path: expected, not informative
    warnings.filterwarnings("ignore", category=NumbaWarning)
    warnings.filterwarnings("ignore", category=RuntimeWarning, message="(Mean of empty slice|invalid value|All-NaN)")

    lines: list[str] = []
    say = lambda s="": (print(s), lines.append(s))  # noqa: E731
    with tempfile.TemporaryDirectory() as tmp, numpy_jax() as backend:
        tmp = Path(tmp)
        if args.data:
            captures = [(Path(d).name, Path(d)) for d in args.data]
        else:
            captures = []
            for s in args.noise:
                t0 = time.perf_counter()
                captures.append(
                    (f"ring6 calibration pose, render.noise_sigma={s:g}", render_capture(tmp / f"noise{s:g}", s))
                )
                print(f"rendered noise_sigma={s:g} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        say("# Triangulation: suittrack vs aniposelib")
        say()
        say(
            f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, "
            f"torch threads {torch.get_num_threads()}; aniposelib {getattr(aniposelib, '__version__', '?')}, "
            f"its jax calls run on: {backend}; times: median of {args.repeats} runs after a warm-up."
        )
        say(
            "3-D errors: distance to the nearest ground-truth cross, over the points every method puts within "
            f"{MAX_GT_DIST * 1e3:.0f} mm of one; reprojection: mean over all observations of all points."
        )
        first = None
        for title, folder in captures:
            t0 = time.perf_counter()
            cams, xy, mask, gt = matched_observations(folder)
            print(f"{title}: detected + matched in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            first = first or (cams, xy, mask, gt)
            cgroup = CameraGroup.load(str(Path(folder) / "calibration.toml"))
            rows, P, kept = evaluate(cams, triangulators(cams, cgroup), xy, mask, gt, args.repeats)
            say()
            say(f"## {title}")
            say()
            say(
                f"{P} matched crosses ({mask.sum()} observations, {mask.sum(1).mean():.2f} views / point), "
                f"{kept} evaluated."
            )
            say()
            for line in _table(rows):
                say(line)
            if backend == "numpy shim":
                say()
                say(
                    "(`anipose triangulate` ran through the NumPy stand-in for jax: its time is a per-point Python "
                    "loop, not jax's.)"
                )

        # the same observation pattern, through a distorted rig, from the exact ground truth
        cams, xy, mask, gt = first
        from scipy.spatial import cKDTree

        d, idx = cKDTree(gt).query(np.nan_to_num(refine_points(cams, _ours_dlt(cams, xy, mask), xy, mask)[0]))
        sel = d < MAX_GT_DIST
        target, mask_d = gt[idx[sel]], mask[sel]
        dcams = _distorted(cams)
        save_calibration(dcams, tmp / "distorted.toml")
        dgroup = CameraGroup.load(str(tmp / "distorted.toml"))
        pix, _ = dcams.project(torch.from_numpy(target))
        pix = pix.numpy().transpose(1, 0, 2)
        rng = np.random.default_rng(0)
        for sigma in (0.0, 0.5):
            obs = np.where(mask_d[..., None], pix + rng.normal(0, sigma, pix.shape), np.nan)
            rows, P, kept = evaluate(dcams, triangulators(dcams, dgroup), obs, mask_d, target, args.repeats)
            say()
            say(
                f"## distorted rig {DISTORTION}, exact projections of {P} ground-truth crosses "
                f"(observation pattern of the first capture), pixel noise sigma {sigma:g} px"
            )
            say()
            say(f"{kept} evaluated.")
            say()
            for line in _table(rows):
                say(line)

        # projection agreement on the ground-truth crosses
        pts = first[3]
        src = captures[0][1] / "calibration.toml"
        agree = [
            (
                "capture's calibration.toml, float64 Cameras, no distortion",
                projection_agreement(load_calibration(src, dtype=torch.float64), pts, tmp / "a"),
            ),
            (
                "capture's calibration.toml, float32 Cameras (load_calibration / load_sequence default)",
                projection_agreement(load_calibration(src), pts, tmp / "b"),
            ),
            (
                f"distorted rig {DISTORTION}, float64 Cameras",
                projection_agreement(_distorted(load_calibration(src, dtype=torch.float64)), pts, tmp / "c"),
            ),
        ]
        say()
        say(
            f"## Projection: aniposelib `CameraGroup.load(save_calibration(...)).project` vs `Cameras.project` "
            f"({len(pts)} ground-truth crosses x {len(first[0])} views)"
        )
        say()
        say("| rig | max difference px |")
        say("|---|---:|")
        for name, diff in agree:
            say(f"| {name} | {diff:.2e} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"\nwrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
