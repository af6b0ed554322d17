import cv2
import imageio.v3 as iio
import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from suittrack.io.video import PALETTE, draw_overlay, overlay_frame, write_overlay_frames, write_overlay_video


def test_draw_overlay_paints_along_segments():
    img = np.full((60, 80), 100, np.uint8)
    # segment 0: a ring (closed square), segment 1: a meridian with a hidden sample in the middle
    ring = np.array([[10, 10], [30, 10], [30, 30], [10, 30]], float)
    mer = np.array([[50, 5], [50, 25], [50, 45], [70, 45]], float)
    pix = np.concatenate([ring, mer])
    visible = np.array([1, 1, 1, 1, 1, 1, 0, 1], bool)
    segment = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    kind = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    line = np.zeros(8, int)
    out = draw_overlay(img, pix, visible, segment, kind, line)
    assert out.shape == (60, 80, 3) and out.dtype == np.uint8
    assert np.array_equal(img, np.full((60, 80), 100, np.uint8))  # input untouched
    c0, c1 = np.array(PALETTE[0]), np.array(PALETTE[1])

    def near(px, c):  # anti-aliased: close to the segment's colour
        return np.abs(px.astype(int) - c).max() <= 40

    assert near(out[10, 20], c0) and near(out[20, 30], c0)
    assert near(out[20, 10], c0)  # the closing edge of the ring
    assert near(out[15, 50], c1)  # visible meridian piece
    assert np.array_equal(out[35, 50], [100, 100, 100]) and np.array_equal(out[45, 60], [100, 100, 100])  # hidden
    assert np.array_equal(out[20, 20], [100, 100, 100]) and np.array_equal(out[50, 5], [100, 100, 100])
    drawn = (out != 100).any(-1)
    assert drawn.sum() < 4 * 20 * 3 + 20 * 3  # thin lines
    # a skeleton: dots and a bone
    sk = draw_overlay(
        img,
        pix,
        np.zeros(8, bool),
        segment,
        kind,
        line,
        joints_pix=np.array([[10.0, 50.0], [70.0, 50.0]]),
        bones=[(0, 1)],
    )
    assert near(sk[50, 40], 255) and (sk[50, 10] != 100).any()
    with pytest.raises(SuitTrackError, match="draw_overlay"):
        draw_overlay(img, pix[:5], visible, segment, kind, line)


@pytest.fixture(scope="module")
def sequence(tiny_dataset):
    return load_sequence(tiny_dataset)


def test_overlay_lies_on_the_white_grid(sequence):
    seq = sequence
    images = seq.read_frame(1)
    views = overlay_frame(images, seq.body, seq.cameras, seq.gt["pose"][1], tile=False, labels=False)
    assert len(views) == seq.num_views
    fractions = []
    for v, out in enumerate(views):
        base = images[v]
        drawn = (out != base[..., None]).any(-1)
        bright = cv2.dilate((base > 128).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert drawn.sum() > 1000
        fractions.append(bright[drawn].mean())
        assert bright.mean() < 0.2  # chance level is low
    assert min(fractions) >= 0.7, fractions
    # a wrong pose (shifted by 6 cm) lines up clearly worse (the grid is dense, so not at chance level)
    wrong = seq.gt["pose"][1].copy()
    wrong[0] += 0.06
    outs = overlay_frame(images, seq.body, seq.cameras, wrong, tile=False, labels=False)
    wrong_fractions = []
    for v, out in enumerate(outs):
        drawn = (out != images[v][..., None]).any(-1)
        bright = cv2.dilate((images[v] > 128).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        wrong_fractions.append(bright[drawn].mean())
    assert np.mean(wrong_fractions) < np.mean(fractions) - 0.15, (fractions, wrong_fractions)


def test_write_overlay_video(sequence, tmp_path):
    seq = sequence
    frames = [seq.read_frame(t) for t in range(3)]
    path = write_overlay_video(
        iter(frames),
        seq.body,
        seq.cameras,
        torch.as_tensor(seq.gt["pose"][:3]),
        tmp_path / "overlay.mp4",
        fps=seq.fps,
        progress=False,
        skeleton=True,
    )
    assert path == tmp_path / "overlay.mp4" and path.stat().st_size > 0
    assert [p.name for p in tmp_path.iterdir()] == ["overlay.mp4"]  # temporary renamed
    video = iio.imread(path)
    h, w = seq.read_view(0, 0).shape
    assert video.shape == (3, 2 * h, 3 * w, 3)  # 5 views tiled 3 per row
    assert video[..., 0].astype(int).sum() > 0
    # views by name, from a Sequence, two columns, no labels
    path = write_overlay_video(
        seq,
        seq.body,
        seq.cameras,
        seq.gt["pose"],
        tmp_path / "two.mp4",
        fps=10,
        views=["cam0", "cam2"],
        progress=False,
        labels=False,
    )
    assert iio.imread(path).shape == (seq.num_frames, h, 2 * w, 3)
    with pytest.raises(SuitTrackError, match="poses"):
        write_overlay_video(
            iter(frames), seq.body, seq.cameras, seq.gt["pose"][:2], tmp_path / "bad.mp4", fps=10, progress=False
        )
    assert not (tmp_path / "bad.mp4").exists() and not list(tmp_path.glob(".*"))


def test_visible_fn_and_frames(sequence, tmp_path):
    seq = sequence
    calls = []

    def nothing_visible(pose, points, normals):
        calls.append((pose.shape, points.shape, normals.shape))
        return torch.zeros(len(seq.cameras), len(points), dtype=torch.bool)

    images = seq.read_frame(0)
    out = overlay_frame(
        images,
        seq.body,
        seq.cameras,
        seq.gt["pose"][0],
        views=[1],
        visible_fn=nothing_visible,
        tile=False,
        labels=False,
    )[0]
    assert np.array_equal(out, np.repeat(images[1][..., None], 3, axis=2))
    assert calls and calls[0][1][1] == 3 and calls[0][1] == calls[0][2]
    paths = write_overlay_frames(seq, seq.body, seq.cameras, seq.gt["pose"], tmp_path / "figs", frames=[2, 0])
    assert [p.name for p in paths] == ["overlay_000000.png", "overlay_000002.png"]
    assert all(cv2.imread(str(p)) is not None for p in paths)
    paths = write_overlay_frames(
        (seq.read_frame(t) for t in range(seq.num_frames)),
        seq.body,
        seq.cameras,
        seq.gt["pose"],
        tmp_path / "views",
        frames=[1],
        views=["cam3"],
        per_view=True,
    )
    assert [p.name for p in paths] == ["overlay_000001_cam3.png"]
    assert cv2.imread(str(paths[0])).shape == images[3].shape + (3,)


def test_a_note_is_written_after_each_camera_name(sequence):
    """The tracker's verdict (``note``: ``LOST`` or the lost segments) is drawn in each view's label, nowhere else."""
    seq = sequence
    images, pose = seq.read_frame(1), seq.gt["pose"][1]
    plain = overlay_frame(images, seq.body, seq.cameras, pose, tile=False)
    noted = overlay_frame(images, seq.body, seq.cameras, pose, tile=False, note="lost: shank_l forearm_r")
    for a, b in zip(plain, noted):
        changed = (a != b).any(-1)
        ys, xs = np.nonzero(changed)
        assert changed.sum() > 50 and ys.max() < 26 and xs.min() > 30  # the text after the name, in the label row


def test_verdict_notes(sequence):
    from suittrack.apps.track_report import verdict_notes

    status = np.array([0, 1, 0])
    seg = np.zeros((3, 9), int)
    seg[2, [3, 8]] = 1
    assert verdict_notes(sequence.body, status, seg) == ["", "LOST", "lost: shank_l forearm_r"]
