"""Cross detection in single views: rendered captures against their projected ground truth, an ideal
drawn grid, and bad input.

Run with ``pytest -s`` to see the measured figures.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from suittrack.acquire.crosses import CrossConfig, ViewCrosses, detect_crosses
from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from tests.conftest import compose_synth

TOL = 1.5  # px: a detection this close to a projected ground-truth cross matches it


def _truth(path):
    """Per view: projected crosses, visibility at facing cosines 0.1 / 0.3 / 0.5 / 0.7, which crosses are on the
    arms (upper arms and forearms), and the GT link matrix."""
    seq = load_sequence(path)
    cams = seq.cameras.to(dtype=torch.float64)
    pix, _ = cams.project(torch.as_tensor(seq.gt["crosses"][0]))
    c = seq.body.suit.crosses()
    args = (
        seq.body,
        torch.as_tensor(seq.gt["pose"][0]),
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
    )
    vis = {k: visible_points(*args, min_cos=k).numpy() for k in (0.1, 0.3, 0.5, 0.7)}
    seg, ring, mer = c["segment"], c["ring"], c["meridian"]
    n_mer = np.array([len(s.grid.meridians) for s in seq.body.suit.segments])[seg]
    dm = (mer[:, None] - mer[None]) % n_mer[:, None]
    along_ring = (ring[:, None] == ring[None]) & ((dm == 1) | (dm == n_mer[:, None] - 1))
    along_mer = (mer[:, None] == mer[None]) & (np.abs(ring[:, None] - ring[None]) == 1)
    link = (seg[:, None] == seg[None]) & (along_ring | along_mer)
    names = [s.name for s in seq.body.suit.segments]
    on_arm = np.isin(seg, [names.index(n) for n in ("upperarm_l", "upperarm_r", "forearm_l", "forearm_r")])
    return {"images": seq.read_frame(0), "pix": pix.numpy(), "vis": vis, "arm": on_arm, "link": link}


def _detect_all(images: np.ndarray) -> tuple[list[ViewCrosses], list[float]]:
    out, times = [], []
    for im in images:
        t = time.perf_counter()
        out.append(detect_crosses(im))
        times.append(time.perf_counter() - t)
    return out, times


def _figures(truth: dict, detections: list[ViewCrosses]) -> dict[str, float]:
    """Recall (all crosses facing the camera at cos >= 0.5 and 0.3, arm crosses at cos >= 0.3), precision,
    sub-pixel error and link precision / recall over all views."""
    hits = {"recall": [0, 0], "recall_03": [0, 0], "arm_recall_03": [0, 0]}
    good = found = 0
    errors, link_ok, link_n, gt_found, gt_n = [], 0, 0, 0, 0
    for v, det in enumerate(detections):
        pix, vis = truth["pix"][v], {k: m[v] for k, m in truth["vis"].items()}
        tree = cKDTree(det.xy) if len(det) else None
        dist = tree.query(pix)[0] if tree else np.full(len(pix), np.inf)
        for key, want in (("recall", vis[0.5]), ("recall_03", vis[0.3]), ("arm_recall_03", vis[0.3] & truth["arm"])):
            hits[key][0] += (dist[want] < TOL).sum()
            hits[key][1] += want.sum()
        if tree is None:
            continue
        d7 = tree.query(pix[vis[0.7]])[0]
        errors += list(d7[d7 < TOL])
        idx = np.flatnonzero(vis[0.1])
        dd, j = cKDTree(pix[idx]).query(det.xy)
        match = np.where(dd < TOL, idx[j], -1)
        good, found = good + (match >= 0).sum(), found + len(match)
        both = (match[det.links[:, 0]] >= 0) & (match[det.links[:, 1]] >= 0)
        link_ok += truth["link"][match[det.links[both, 0]], match[det.links[both, 1]]].sum()
        link_n += both.sum()
        # GT links between two matched detections, and whether they were found
        owner = {int(c): i for i, c in enumerate(match) if c >= 0}
        cs = np.array(sorted(owner))
        a, b = np.nonzero(np.triu(truth["link"][np.ix_(cs, cs)]))
        have = {tuple(p) for p in det.links.tolist()}
        pairs = [tuple(sorted((owner[int(cs[i])], owner[int(cs[k])]))) for i, k in zip(a, b)]
        gt_found, gt_n = gt_found + sum(p in have for p in pairs), gt_n + len(pairs)
    e = np.array(errors)
    return {
        **{k: h / max(n, 1) for k, (h, n) in hits.items()},
        "precision": good / max(found, 1),
        "median_px": float(np.median(e)),
        "p90_px": float(np.percentile(e, 90)),
        "link_precision": link_ok / max(link_n, 1),
        "link_recall": gt_found / max(gt_n, 1),
        "detections": int(found),
    }


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """The calibration pose seen by the 6-camera ring, noise-free, with image noise sigma 8 and blurred by 2 px."""
    from synth.generate import generate

    base = tmp_path_factory.mktemp("crosses")
    out = {}
    for name, extra in (("clean", []), ("noise8", ["render.noise_sigma=8"]), ("blur2", ["render.blur_px=2"])):
        path = generate(
            compose_synth(
                ["motion=calibration", "rig=ring6", "frames=1", f"out={base / name}", "progress=false", *extra]
            )
        )
        truth = _truth(path)
        detections, times = _detect_all(truth["images"])
        out[name] = (truth, detections, times)
    return out


def _report(name: str, fig: dict[str, float]) -> None:
    print(
        f"\n{name}: recall {fig['recall']:.3f} (cos >= 0.5), {fig['recall_03']:.3f} (cos >= 0.3), arms "
        f"{fig['arm_recall_03']:.3f} (cos >= 0.3)  precision {fig['precision']:.3f}  sub-pixel median "
        f"{fig['median_px']:.3f} px  p90 {fig['p90_px']:.3f} px  links precision {fig['link_precision']:.3f}  "
        f"recall {fig['link_recall']:.3f}  ({fig['detections']} detections)"
    )


def test_noise_free_capture(captures):
    truth, detections, _ = captures["clean"]
    fig = _figures(truth, detections)
    _report("noise-free", fig)
    # measured: recall 0.981 (cos >= 0.5), 0.952 (cos >= 0.3), arms 0.905 (cos >= 0.3), precision 0.973,
    # median 0.125 px, p90 0.31 px, links 0.988 / 0.981
    assert fig["recall"] > 0.95 and fig["recall_03"] > 0.92 and fig["arm_recall_03"] > 0.86
    assert fig["precision"] >= 0.95
    assert fig["median_px"] < 0.15 and fig["p90_px"] < 0.4
    assert fig["link_precision"] > 0.97 and fig["link_recall"] > 0.96


def test_noise_sigma8_capture(captures):
    truth, detections, _ = captures["noise8"]
    fig = _figures(truth, detections)
    _report("noise sigma 8", fig)
    # measured: recall 0.976 (cos >= 0.5), 0.943 (cos >= 0.3), arms 0.886 (cos >= 0.3), precision 0.973,
    # median 0.133 px, p90 0.375 px, links 0.990 / 0.983
    assert fig["recall"] > 0.94 and fig["recall_03"] > 0.91 and fig["arm_recall_03"] > 0.84
    assert fig["precision"] >= 0.95
    assert fig["median_px"] < 0.16 and fig["p90_px"] < 0.45
    assert fig["link_precision"] > 0.97 and fig["link_recall"] > 0.96


def test_blurred_capture(captures):
    """2 px of optical blur dims the lines and fills the black between them in: at a fixed grey level (128) the
    crossings merge into blobs and the dimmer lines vanish. The ridge contrast finds the lines again."""
    truth, former_det, _ = captures["blur2"]
    blurred = CrossConfig(local_threshold=True, fallback_radii=(4.0, 3.0, 5.0, 6.0))
    fig = _figures(truth, [detect_crosses(im, blurred) for im in truth["images"]])
    _report("blur 2 px", fig)
    # measured: recall 0.421 (cos >= 0.5), 0.318 (cos >= 0.3), arms 0.177 (cos >= 0.3), precision 0.921, median
    # 0.203 px, p90 0.62 px, links 0.985 / 1.000. The default (fixed threshold, fallback radii 4 and 3 px): recall
    # 0.057; the fixed threshold with radii 4, 3, 5, 6: 0.299
    assert fig["recall"] > 0.35 and fig["recall_03"] > 0.26
    assert fig["precision"] >= 0.9
    assert fig["median_px"] < 0.25
    fixed = _figures(truth, former_det)  # the default (fixed threshold, radii 4 and 3)
    assert fixed["recall"] < 0.1  # the failure the local threshold addresses


def test_time_per_view(captures):
    times = sorted(captures["clean"][2] + captures["noise8"][2])
    median_ms = 1000 * times[len(times) // 2]
    print(f"\ntime per 640x480 view: median {median_ms:.1f} ms over {len(times)} views")
    assert median_ms < 200  # measured 25-40 ms on 2 shared CPU cores; a loose bound against pathological slow-downs


def test_output_layout(captures):
    det = captures["clean"][1][0]
    n = len(det)
    assert n > 50
    assert det.xy.shape == (n, 2) and det.xy.dtype == np.float64
    assert det.score.shape == (n,) and det.score.dtype == np.float64
    assert ((det.score >= CrossConfig().min_score) & (det.score <= 1)).all()
    assert det.arms.dtype == np.int64 and set(det.arms.tolist()) <= {2, 3, 4}
    assert det.links.dtype == np.int64 and det.links.ndim == 2 and det.links.shape[1] == 2
    assert (det.links[:, 0] < det.links[:, 1]).all() and det.links.max() < n
    assert len(np.unique(det.links, axis=0)) == len(det.links)


def _drawn_grid(
    n: int, spacing: float, width: float, angle_deg: float, centre: tuple[float, float], size: int = 150, ss: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A flat n x n grid (lines from the first to the last line, as on the suit) drawn at ``ss`` x supersampling.

    Returns:
        ``(size, size)`` uint8 image, ``(n * n, 2)`` true crosses (pixels), ``(n * n, 2)`` their lattice indices.
    """
    g = (np.arange(size * ss) + 0.5) / ss - 0.5  # supersample centres, in output pixels (centres at integers)
    x, y = np.meshgrid(g, g)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    end = (n - 1) * spacing
    origin = (centre[0] - end / 2 * (c - s), centre[1] - end / 2 * (s + c))
    u, v = c * (x - origin[0]) + s * (y - origin[1]), -s * (x - origin[0]) + c * (y - origin[1])
    near_u = np.abs(u - np.clip(np.round(u / spacing), 0, n - 1) * spacing) <= width / 2
    near_v = np.abs(v - np.clip(np.round(v / spacing), 0, n - 1) * spacing) <= width / 2
    span_u, span_v = (np.abs(w - end / 2) <= end / 2 + width / 2 for w in (u, v))
    suit = (np.abs(u - end / 2) < end / 2 + 6) & (np.abs(v - end / 2) < end / 2 + 6)
    fine = np.where((near_u & span_v) | (near_v & span_u), 240.0, np.where(suit, 15.0, 115.0)).astype(np.float32)
    image = np.rint(cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA)).astype(np.uint8)
    ij = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), axis=-1).reshape(-1, 2)
    pu, pv = ij[:, 0] * spacing, ij[:, 1] * spacing
    return image, np.stack([origin[0] + c * pu - s * pv, origin[1] + s * pu + c * pv], axis=1), ij


@pytest.mark.parametrize(
    "angle_deg, spacing, width",
    [
        (0.0, 12.0, 3.0),
        (20.0, 10.0, 2.5),
        (45.0, 12.0, 3.0),
        (60.0, 14.0, 3.5),
        (0.0, 14.0, 3.5),
        (40.0, 14.0, 3.5),
        (45.0, 8.0, 2.5),
        (85.0, 14.0, 3.5),
    ],
)
def test_drawn_grid_positions_arms_and_links(angle_deg, spacing, width):
    n = 6
    image, true_xy, ij = _drawn_grid(n, spacing, width, angle_deg, centre=(75.3, 74.6))
    det = detect_crosses(image)
    assert len(det) == n * n
    d, j = cKDTree(det.xy).query(true_xy)
    assert len(np.unique(j)) == n * n and d.max() < 1.0
    on_edge = ((ij == 0) | (ij == n - 1)).sum(axis=1)  # 0 inner cross, 1 T on the border, 2 corner
    assert (det.arms[j] == np.array([4, 3, 2])[on_edge]).all()
    # measured maxima over rotations 0-85 deg in 5 deg steps, spacings 8-14 px, lines 2.5-3.5 px: crosses 0.16 px,
    # T-junctions 0.55 px, corners 0.76 px
    assert d[on_edge == 0].max() < 0.25
    # the links are exactly the lattice's edges
    want = {tuple(sorted((j[a], j[b]))) for a in range(n * n) for b in range(n * n) if np.abs(ij[a] - ij[b]).sum() == 1}
    assert {tuple(p) for p in det.links.tolist()} == want


@pytest.mark.parametrize("level", [115, 0])
def test_blank_images_give_no_crosses(level):
    det = detect_crosses(np.full((480, 640), level, np.uint8))
    assert len(det) == 0 and det.xy.shape == (0, 2) and det.score.shape == (0,) and det.links.shape == (0, 2)


def test_overexposed_image_is_fast_and_empty():
    t = time.perf_counter()
    det = detect_crosses(np.full((480, 640), 255, np.uint8))
    assert len(det) == 0 and time.perf_counter() - t < 1.0


@pytest.mark.parametrize(
    "bad", [np.zeros((48, 64), np.float32), np.zeros((48, 64, 3), np.uint8), np.zeros(64, np.uint8), [[0, 1], [2, 3]]]
)
def test_bad_input_is_one_clear_error(bad):
    with pytest.raises(SuitTrackError) as info:
        detect_crosses(bad)
    message = str(info.value)
    assert "\n" not in message and "(H, W) uint8" in message and "detect_crosses" in message


def test_config_is_used():
    image, _, _ = _drawn_grid(5, 12.0, 3.0, 10.0, centre=(75.0, 75.0))
    assert len(detect_crosses(image, CrossConfig(min_score=0.95))) == 0
    assert len(detect_crosses(image, CrossConfig(threshold=250.0))) == 0
    assert len(detect_crosses(image, CrossConfig(local_threshold=True, min_contrast=250.0, sharp_fraction=2.0))) == 0
