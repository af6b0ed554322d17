"""Post-processing of tracked sequences (suittrack.io.postprocess): gaps, gap filling, the zero-phase Butterworth
filter's attenuation at known frequencies, and no filtering across a gap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from suittrack.errors import SuitTrackError
from suittrack.io.postprocess import PostprocessConfig, fill_everywhere, postprocess, runs

FPS = 100.0


def cfg(**options) -> PostprocessConfig:
    return PostprocessConfig.from_dict(options)


def signal(x: np.ndarray, D: int = 8, J: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A pose ``(T, D)`` (root rotation zero) and joints ``(T, J, 3)`` with every coordinate ``x (T,)``."""
    pose = np.zeros((len(x), D))
    pose[:, [0, 1, 2, 6, 7]] = x[:, None]
    return pose, np.repeat(x[:, None, None], J, 1).repeat(3, 2)


def butterworth_gain(f: float, fc: float, order: int, fs: float) -> float:
    """The magnitude of a digital Butterworth low-pass (bilinear transform), squared by the forward-backward pass."""
    return 1.0 / (1.0 + (np.tan(np.pi * f / fs) / np.tan(np.pi * fc / fs)) ** (2 * order))


def test_runs():
    assert runs(np.array([1, 1, 0, 1, 0, 0, 1], bool)) == [(0, 2), (3, 4), (6, 7)]
    assert runs(np.zeros(3, bool)) == []


@pytest.mark.parametrize("f", [2.0, 10.0, 20.0])
def test_attenuation_at_known_frequencies(f):
    # 10 s of a sine at f Hz, 10 Hz cutoff, order 4, 100 fps: the middle 6 s has the amplitude |H(f)|^2
    t = np.arange(1000) / FPS
    pose, joints = signal(np.sin(2 * np.pi * f * t))
    out = postprocess(pose, joints, np.zeros(len(t), bool), FPS, cfg(filter={"cutoff_hz": 10.0, "order": 4}))
    mid = slice(200, 800)
    expected = butterworth_gain(f, 10.0, 4, FPS)
    for y in (out.joints[:, 1, 2], out.pose[:, 0], out.pose[:, 7]):
        # zero phase: the output is the input scaled, no lag
        gain = float(np.dot(y[mid], np.sin(2 * np.pi * f * t[mid])) / np.dot(*[np.sin(2 * np.pi * f * t[mid])] * 2))
        assert gain == pytest.approx(expected, abs=2e-3), (f, gain, expected)
        assert np.abs(y[mid] - gain * np.sin(2 * np.pi * f * t[mid])).max() < 5e-3
    assert butterworth_gain(10.0, 10.0, 4, FPS) == pytest.approx(0.5)  # -6 dB at the cutoff
    assert out.report.filter.filtered_stretches == [[0, 999]] and out.filtered.all()


def test_never_filters_across_a_gap():
    # a step between two stretches: filtered apart, each equals the filter of that stretch alone
    T = 200
    x = np.where(np.arange(T) < 100, 0.0, 1.0) + 0.01 * np.sin(np.arange(T))
    lost = np.zeros(T, bool)
    lost[95:105] = True
    pose, joints = signal(x)
    c = cfg(filter={"cutoff_hz": 5.0})
    out = postprocess(pose, joints, lost, FPS, c)
    assert np.isnan(out.joints[95:105]).all() and np.isnan(out.pose[95:105]).all()
    assert out.report.gaps_left == [[95, 104]]
    alone = postprocess(*signal(x[:95]), np.zeros(95, bool), FPS, c)
    np.testing.assert_allclose(out.joints[:95], alone.joints, atol=1e-12)
    # nothing of the step leaks into the first stretch: it stays near 0 up to the gap
    assert np.abs(out.joints[:95, 0, 0]).max() < 0.02
    assert out.report.filter.filtered_stretches == [[0, 94], [105, 199]]


def test_short_stretches_are_left_unfiltered_and_reported():
    T = 40
    lost = np.zeros(T, bool)
    lost[[10, 30]] = True  # stretches [0, 9], [11, 29], [31, 39]: 10, 19, 9 frames; order 4 pads 15
    pose, joints = signal(np.random.default_rng(0).normal(size=T))
    out = postprocess(pose, joints, lost, FPS, cfg(filter={"cutoff_hz": 5.0}))
    rep = out.report.filter
    assert rep.filtered_stretches == [[11, 29]] and rep.unfiltered_stretches == [[0, 9], [31, 39]]
    np.testing.assert_array_equal(out.joints[:10], joints[:10])
    assert not np.allclose(out.joints[11:30], joints[11:30])


def test_gap_filling_linear_and_cubic():
    T = 30
    t = np.arange(T, dtype=float)
    lost = np.zeros(T, bool)
    lost[[0, 5, 6, 7, 15, 16, 17, 18, 19, 29]] = True  # start, 3 frames, 5 frames, end
    for method, x in (("linear", 0.1 * t - 1), ("cubic", 1e-3 * (t - 10) ** 3 + 0.02 * t**2)):
        pose, joints = signal(x)
        pose[lost] = joints[lost] = 99.0  # the tracker's predictions: never used
        out = postprocess(pose, joints, lost, FPS, cfg(fill_gaps_max_frames=3, fill_method=method))
        assert out.report.filled_frames == [5, 6, 7] and out.report.gaps_left == [[0, 0], [15, 19], [29, 29]]
        np.testing.assert_allclose(out.joints[5:8, :, :], signal(x)[1][5:8], atol=1e-9)  # exact for its degree
        np.testing.assert_allclose(out.pose[5:8, 7], x[5:8], atol=1e-9)
        assert np.isnan(out.joints[[0, 15, 19, 29]]).all()
        np.testing.assert_array_equal(out.filled, np.isin(np.arange(T), [5, 6, 7]))
    assert postprocess(pose, joints, lost, FPS, cfg()).report.filled_frames == []  # 0: fill none


def test_root_rotation_is_slerped_and_filtered_as_a_rotation():
    # a turn about z at 1 rad/s through +-pi, where the rotation vector jumps from +pi to -pi
    T = 200
    angle = np.pi - 1.0 + np.arange(T) / FPS
    rotvec = Rotation.from_euler("z", angle[:, None]).as_rotvec()
    assert np.abs(np.diff(rotvec[:, 2])).max() > 6  # the jump
    pose = np.zeros((T, 6))
    pose[:, 3:6] = rotvec
    lost = np.zeros(T, bool)
    lost[98:102] = True  # across the jump
    out = postprocess(pose, np.zeros((T, 1, 3)), lost, FPS, cfg(fill_gaps_max_frames=4, filter={"cutoff_hz": 6.0}))
    got = Rotation.from_rotvec(out.pose[:, 3:6])
    err = (got * Rotation.from_euler("z", angle[:, None]).inv()).magnitude()
    # a constant-rate turn is unchanged by slerp and the low-pass (no trace of the jump), up to filtfilt's edge
    # transients in the first and last frames
    assert err[20:-20].max() < 3e-4 and err.max() < 5e-3  # 0.02 and 0.3 degrees


def test_fill_everywhere_interpolates_every_gap_and_holds_the_ends():
    T = 12
    pose = np.zeros((T, 7))
    pose[:, 6] = np.arange(T)
    gap = np.isin(np.arange(T), [0, 1, 4, 5, 6, 7, 11])
    out = fill_everywhere(np.where(gap[:, None], np.nan, pose), gap)
    np.testing.assert_allclose(out[:, 6], [2, 2, 2, 3, 4, 5, 6, 7, 8, 9, 10, 10])
    with pytest.raises(SuitTrackError, match="every frame is lost"):
        fill_everywhere(pose, np.ones(T, bool))


def test_config_errors():
    with pytest.raises(
        SuitTrackError,
        match=r"^filter.cutoff_hz=50: expected a frequency below the Nyquist "
        r"frequency 50 Hz of this run \(100 fps\)$",
    ):
        postprocess(*signal(np.zeros(20)), np.zeros(20, bool), FPS, cfg(filter={"cutoff_hz": 50}))
    with pytest.raises(SuitTrackError, match="^fill_gaps_max_frames=1.5: expected an integer >= 0"):
        cfg(fill_gaps_max_frames=1.5)
    with pytest.raises(SuitTrackError, match="^smooth: not an option"):
        cfg(smooth=True)
    assert cfg(filter={"cutoff_hz": 6}).filter.cutoff_hz == 6.0
    assert PostprocessConfig.from_dict(None).filter.cutoff_hz is None
