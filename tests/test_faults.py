"""Fault injection (issue 19): every bad input, filesystem fault and signal ends in one ``error: ...`` line (or a
correct result), a non-zero exit status, no traceback and nothing half-written at ``out=``.

Most cases run the apps in this process (Hydra's composition and our checks take well under a second); the full and
read-only disk are simulated by a writer that raises the ``OSError`` the kernel would (and a real tiny tmpfs where
this process may mount one); signals are sent to a child ``suittrack-synth``.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from suittrack.errors import SuitTrackError
from suittrack.files import remove_stale_temporaries
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.hydra_app import hydra_entry
from suittrack.interrupt import MESSAGE
from suittrack.io.dataset import load_sequence
from suittrack.io.output import write_folder

BIN = Path(sys.executable).parent
SYNTH_FAST = ["frames=1", "rig=mono", "progress=false"]


def run_app(main, args: list[str], monkeypatch, capsys) -> tuple[int, list[str]]:
    """Run a Hydra app's ``main`` in this process with ``args``: its exit status and its stderr lines. The signal
    handlers it installs are put back afterwards (they would otherwise replace pytest's)."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(sys, "argv", ["suittrack-app", *args])
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    return code, capsys.readouterr().err.splitlines()


def assert_one_error(code: int, err: list[str], *words: str, status: int | None = None) -> str:
    """Exactly one stderr line, ``error: ...``, containing ``words``; a non-zero (or the given) exit status."""
    assert code != 0 if status is None else code == status, (code, err)
    assert len(err) == 1 and err[0].startswith("error: "), err
    for w in words:
        assert w in err[0], (w, err[0])
    return err[0]


def leftovers(folder: Path) -> list[str]:
    """Hidden temporary folders of our writers under ``folder``."""
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name or ".old-" in p.name)


@pytest.fixture()
def synth_main():
    from synth.generate import main

    return main


@pytest.fixture()
def track_main():
    from suittrack.apps.track import main

    return main


# ------------------------------------------------------------------ out= that is not a folder


def test_out_is_a_file(tmp_path, synth_main, monkeypatch, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    code, err = run_app(synth_main, [*SYNTH_FAST, f"out={f}"], monkeypatch, capsys)
    assert_one_error(code, err, f"out={f}", "not a folder")
    assert f.read_text() == "mine"


def test_out_under_a_file(tmp_path, synth_main, monkeypatch, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    code, err = run_app(synth_main, [*SYNTH_FAST, f"out={f}/data"], monkeypatch, capsys)
    assert_one_error(code, err, "is a file, not a folder")
    assert f.read_text() == "mine"


# ------------------------------------------------------------------ full and read-only disks


@pytest.mark.parametrize(
    "code_, words", [(errno.ENOSPC, "no space left on device"), (errno.EROFS, "read-only file system")]
)
def test_synth_disk_fault_while_writing(tmp_path, synth_main, monkeypatch, capsys, code_, words):
    def fail(path, image):
        raise OSError(code_, os.strerror(code_), str(path))

    monkeypatch.setattr("synth.writer.PngWriter._write", staticmethod(fail))
    out = tmp_path / "data"
    code, err = run_app(synth_main, [*SYNTH_FAST, f"out={out}"], monkeypatch, capsys)
    line = assert_one_error(code, err, f"out={out}", words, "nothing was written", status=1)
    assert f"{out}/frames/cam0/000000.png" in line  # the file as the user knows it, not the hidden temporary one
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("code_", [errno.ENOSPC, errno.EROFS, errno.EACCES, errno.ENOTDIR, errno.EEXIST])
def test_any_oserror_of_a_command_is_one_line(tmp_path, monkeypatch, capsys, code_):
    target = tmp_path / "somewhere" / "file.bvh"

    def task(cfg):
        raise OSError(code_, os.strerror(code_), str(target))

    main = hydra_entry("export")(task)
    code, err = run_app(main, [f"run={tmp_path}"], monkeypatch, capsys)
    assert_one_error(code, err, str(target), os.strerror(code_).lower(), status=1)


def test_track_full_disk_at_the_end(tmp_path, tiny_dataset, track_main, monkeypatch, capsys):
    def full(folder, command):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(Path(folder) / ".suittrack-output.json"))

    monkeypatch.setattr("suittrack.io.output.mark_complete", full)
    out = tmp_path / "track"
    code, err = run_app(
        track_main, [f"data={tiny_dataset}", f"out={out}", "video=false", "progress=false"], monkeypatch, capsys
    )
    err = [e for e in err if not e.startswith("warning:")]
    assert_one_error(code, err, "no space left on device", "nothing was written", status=1)
    assert not out.exists() and leftovers(tmp_path) == []


def _mount_tmpfs(path: Path, options: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return (
        subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True).returncode == 0
    )


@pytest.mark.parametrize("options, words", [("size=200k", "no space left on device"), ("size=1m,ro", "not writable")])
def test_synth_real_tiny_tmpfs(tmp_path, synth_main, monkeypatch, capsys, options, words):
    mnt = tmp_path / "mnt"
    if not _mount_tmpfs(mnt, options):
        pytest.skip("cannot mount a tmpfs here (needs root and mount); the simulated cases above cover it")
    try:
        out = mnt / "data"
        code, err = run_app(synth_main, ["frames=3", "rig=ring5", "progress=false", f"out={out}"], monkeypatch, capsys)
        assert_one_error(code, err, f"out={out}", words, status=1)
        assert os.listdir(mnt) == []
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


# ------------------------------------------------------------------ Hydra's own errors, appends, values


@pytest.mark.parametrize(
    "arg, words",
    [
        ("bogus_key=3", ["bogus_key: unknown option of suittrack-synth"]),
        ("rig.bogus=1", ["rig.bogus: unknown option"]),
        ("tracker.bogus=1", ["tracker.bogus: unknown option"]),
        ("seed=[1", ["seed=[1: cannot parse"]),
        ("out=dätä", ["cannot parse", "quote the value", 'out="dätä"']),
        ("+seed=3", ["seed is already an option"]),
    ],
)
def test_hydra_errors_are_one_line(tmp_path, synth_main, monkeypatch, capsys, arg, words):
    code, err = run_app(synth_main, [*SYNTH_FAST, f"out={tmp_path / 'x'}", arg], monkeypatch, capsys)
    assert_one_error(code, err, *words, status=2)
    assert list(tmp_path.iterdir()) == []


def test_append_is_refused(tmp_path, synth_main, monkeypatch, capsys):
    code, err = run_app(synth_main, [*SYNTH_FAST, f"out={tmp_path / 'x'}", "+bogus_key=3"], monkeypatch, capsys)
    assert_one_error(code, err, "+bogus_key=3", "not an option of suittrack-synth", status=1)
    assert list(tmp_path.iterdir()) == []


def test_append_into_a_free_form_table_is_allowed(tmp_path, track_main, monkeypatch, capsys):
    code, err = run_app(
        track_main, [f"data={tmp_path / 'none'}", f"out={tmp_path / 'o'}", "+auto.yaw_steps=8"], monkeypatch, capsys
    )
    assert_one_error(code, err, "dataset folder not found", status=1)  # got past the checks to the dataset


@pytest.mark.parametrize(
    "arg, words",
    [
        ("seed=abc", ["seed=abc: expected an integer"]),
        ("seed=-1", ["seed=-1: expected an integer >= 0"]),
        ("fps=inf", ["fps=inf: expected a finite number"]),
        ("fps=0", ["fps=0: expected a finite number > 0"]),
        ("rig.hfov_deg=0", ["rig.hfov_deg=0", "> 0 and < 180"]),
        ("rig.hfov_deg=180", ["rig.hfov_deg=180", "> 0 and < 180"]),
        ("rig.image_size=[100000,100000]", ["rig.image_size=", "OpenGL limit"]),
        ("render.noise_sigma=abc", ["render.noise_sigma=abc: expected a number"]),
        ("progress=maybe", ["progress=maybe: expected true or false"]),
    ],
)
def test_bad_values_name_the_key(tmp_path, synth_main, monkeypatch, capsys, arg, words):
    rig = [] if arg.startswith("rig.hfov") else ["rig=mono"]
    code, err = run_app(
        synth_main, ["frames=1", "progress=false", *rig, f"out={tmp_path / 'x'}", arg], monkeypatch, capsys
    )
    assert_one_error(code, err, *words, status=1)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("arg", ["tracker.search.range=abc", "tracker.search.range=0", "max_recoveries=1.5"])
def test_bad_tracker_values_name_the_key(tmp_path, tiny_dataset, track_main, monkeypatch, capsys, arg):
    code, err = run_app(track_main, [f"data={tiny_dataset}", f"out={tmp_path / 'o'}", arg], monkeypatch, capsys)
    assert_one_error(code, err, arg.split("=")[0], "expected an integer", status=1)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "arg, new, status",
    [
        ("tracker.search_range=4", "tracker.search.range", 2),
        ("+tracker.coarse_vertical_m=0.1", "tracker.coarse.vertical_m", 1),
        ("tracker.outlines=true", "tracker.outlines.enabled", 1),
    ],
)
def test_former_flat_tracker_options_name_their_new_place(
    tmp_path, tiny_dataset, track_main, monkeypatch, capsys, arg, new, status
):
    """The tracker's options were flat before issue 14: an old override fails at once, naming where it went."""
    code, err = run_app(track_main, [f"data={tiny_dataset}", f"out={tmp_path / 'o'}", arg], monkeypatch, capsys)
    old = arg.lstrip("+").split("=")[0]
    assert_one_error(code, err, f"{old}: this option is now {new}", status=status)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ camera models


def _calibration(tmp_path: Path, edit) -> Path:
    cams = Cameras.ring(2, 5.0, 1.3, (0.0, 0.0, 1.0), (640, 480), 40.0, 0.0)
    path = tmp_path / "calibration.toml"
    save_calibration(cams, path)
    doc = tomllib.loads(path.read_text())
    edit(doc["cam_1"])
    path.write_text(tomli_w.dumps(doc))
    return path


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda c: c["matrix"][2].__setitem__(0, 0.5), ["[cam_1].matrix", "bottom row [0, 0, 1]"]),
        (lambda c: c["matrix"][2].__setitem__(2, 2.0), ["[cam_1].matrix", "bottom row [0, 0, 1]"]),
        (lambda c: c["matrix"][1].__setitem__(0, 3.0), ["[cam_1].matrix", "upper-triangular"]),
        (lambda c: c["matrix"][1].__setitem__(1, -600.0), ["[cam_1].matrix", "focal lengths must be positive"]),
        (
            lambda c: c.__setitem__("distortions", [50.0, 0.0, 0.0, 0.0, 0.0]),
            ["[cam_1].distortions", "k1, k2, k3 = 50"],
        ),
        (lambda c: c.__setitem__("distortions", [-3.0, 0.0, 0.0, 0.0, 0.0]), ["[cam_1].distortions", "monotonic"]),
    ],
)
def test_implausible_camera_models_are_refused(tmp_path, edit, words):
    path = _calibration(tmp_path, edit)
    with pytest.raises(SuitTrackError) as info:
        load_calibration(path)
    for w in words:
        assert w in str(info.value)


def test_a_real_lens_loads(tmp_path):
    path = _calibration(tmp_path, lambda c: c.__setitem__("distortions", [-0.3, 0.1, 0.001, -0.001, 0.0]))
    assert load_calibration(path).dist[1, 0].item() == pytest.approx(-0.3)


def test_mixed_resolution_rig_renders_each_view_at_its_size(tmp_path, suit_model):
    from synth.render import SuitRenderer

    def half(cam):
        cam["size"] = [320, 240]
        cam["matrix"] = (np.array(cam["matrix"]) * [[0.5], [0.5], [1.0]]).tolist()

    mixed = load_calibration(_calibration(tmp_path, half))
    doc = tomllib.loads((tmp_path / "calibration.toml").read_text())
    alone = tmp_path / "alone.toml"
    alone.write_text(tomli_w.dumps({"cam_0": doc["cam_1"], "metadata": doc["metadata"]}))
    pose = np.zeros(suit_model.num_dofs)
    renderer = SuitRenderer(suit_model, mixed)
    try:
        images = renderer.render(pose)[0]
    finally:
        renderer.close()
    reference = SuitRenderer(suit_model, load_calibration(alone))
    try:
        expected = reference.render(pose)[0][0]
    finally:
        reference.close()
    assert [im.shape for im in images] == [(480, 640), (240, 320)]
    assert (expected > 128).sum() > 100  # the suit is in view
    assert np.array_equal(images[1], expected)


# ------------------------------------------------------------------ frame discovery


@pytest.fixture()
def dataset(tmp_path, tiny_dataset) -> Path:
    return Path(shutil.copytree(tiny_dataset, tmp_path / "d"))


def test_stray_files_are_ignored_with_a_warning(dataset, capsys):
    (dataset / "frames" / "cam1" / "preview.png").write_bytes((dataset / "frames" / "cam1" / "000000.png").read_bytes())
    (dataset / "frames" / "cam1" / "7.png").write_bytes(b"x")  # another padding, no frame 7 otherwise
    seq = load_sequence(dataset)
    assert seq.num_frames == 4 and seq.gt["pose"].shape[0] == 4
    err = capsys.readouterr().err
    assert "warning:" in err and "preview.png" in err and "7.png" in err and "cam1" in err
    assert len(seq.ignored) == 1 and "ignored 2 file(s)" in seq.ignored[0]


def test_duplicate_frame_numbers_name_both_files(dataset):
    cam = dataset / "frames" / "cam2"
    shutil.copy(cam / "000002.png", cam / "2.png")
    with pytest.raises(SuitTrackError) as info:
        load_sequence(dataset)
    assert "2.png" in str(info.value) and "000002.png" in str(info.value) and "cam2" in str(info.value)


@pytest.mark.timeout(20)
def test_a_fifo_named_like_a_frame_is_not_opened(dataset, capsys):
    cam = dataset / "frames" / "cam3"
    (cam / "000002.png").unlink()
    os.mkfifo(cam / "000002.png")
    seq = load_sequence(dataset)
    fr = seq.read_frame_masked(2)
    assert not fr.valid[3] and fr.valid[[0, 1, 2, 4]].all()
    assert "not a regular file" in fr.problems[0].detail
    assert "000002.png (not a regular file)" in capsys.readouterr().err


def test_frames_folder_without_calibration_camera(dataset):
    shutil.copytree(dataset / "frames" / "cam4", dataset / "frames" / "cam9")
    with pytest.raises(SuitTrackError, match=r"frames/ has folder\(s\) cam9 that are not cameras"):
        load_sequence(dataset)


def test_calibration_camera_without_frames_folder(dataset):
    shutil.rmtree(dataset / "frames" / "cam4")
    with pytest.raises(SuitTrackError, match="camera 'cam4' of calibration.toml has no frames folder"):
        load_sequence(dataset)


# ------------------------------------------------------------------ stale temporaries, report


def _dead_pid() -> int:
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


def test_stale_temporaries_of_dead_runs_are_removed(tmp_path, capsys):
    stale = tmp_path / f".run.tmp-{_dead_pid()}-abc"
    (stale / "frames").mkdir(parents=True)
    live = tmp_path / f".run.tmp-{os.getpid()}-xyz"  # a run writing now: left alone
    live.mkdir()
    other = tmp_path / f".other.tmp-{_dead_pid()}-abc"  # another output's: not ours to judge
    other.mkdir()
    with write_folder(tmp_path / "run", "track") as tmp:
        (tmp / "a.txt").write_text("a")
    assert not stale.exists() and live.is_dir() and other.is_dir()
    assert f"removed {stale}" in capsys.readouterr().err
    assert remove_stale_temporaries(tmp_path / "run") == []


def test_report_skips_a_metrics_json_that_is_a_list(tmp_path, capsys):
    from experiments.report import main

    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "metrics.json").write_text("[1, 2]")
    (tmp_path / "good").mkdir()
    (tmp_path / "good" / "metrics.json").write_text(json.dumps({"mpjpe_mm": 2.0, "frames_lost": 0}))
    main([str(tmp_path)])
    captured = capsys.readouterr()
    assert "bad/metrics.json: skipped (expected a JSON object, got a list)" in captured.err
    assert "good" in captured.out and "Traceback" not in captured.err
    (tmp_path / "good" / "metrics.json").unlink()
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path)])
    assert info.value.code == 1 and capsys.readouterr().err.splitlines()[-1].startswith("error: ")


# ------------------------------------------------------------------ signals sent to a child process


def _start_synth(out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.Popen(
        [str(BIN / "suittrack-synth"), "frames=300", "rig=mono", "progress=false", f"out={out}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a suite started in the background (``cmd &``) ignores SIGINT, and a child would inherit that; a terminal's
        # child does not
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _interrupt(child: subprocess.Popen, sig: int) -> tuple[int, list[str]]:
    child.send_signal(sig)
    _, err = child.communicate(timeout=30)
    return child.returncode, err.splitlines()


@pytest.mark.parametrize(
    "sig, status",
    [(signal.SIGINT, 130), pytest.param(signal.SIGTERM, 143, marks=pytest.mark.slow)],  # the same path (5 s)
)
def test_signal_while_writing_cleans_up(tmp_path, sig, status):
    out = tmp_path / "data"
    child = _start_synth(out)
    deadline = time.time() + 40
    while not leftovers(tmp_path) and time.time() < deadline and child.poll() is None:
        time.sleep(0.1)
    assert leftovers(tmp_path), "the child never started writing"
    time.sleep(0.5)  # some frames written
    code, err = _interrupt(child, sig)
    assert code == status and err == [f"error: {MESSAGE}"], (code, err)
    assert list(tmp_path.iterdir()) == []


def test_sigint_during_the_imports_is_one_line(tmp_path):
    child = _start_synth(tmp_path / "data")
    time.sleep(0.3)  # importing torch, hydra ...
    code, err = _interrupt(child, signal.SIGINT)
    assert code == 130 and err == [f"error: {MESSAGE}"]
    assert list(tmp_path.iterdir()) == []


def test_a_swallowed_interrupt_never_commits(tmp_path):
    from suittrack.interrupt import Interrupted, install_unwinding

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        install_unwinding()
        with pytest.raises(Interrupted) as info, write_folder(tmp_path / "run", "track") as tmp:
            (tmp / "a.txt").write_text("a")
            try:  # library code with a bare except (or a __del__) swallows the KeyboardInterrupt
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1)
            except BaseException:
                pass
        assert info.value.code == 143
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_in_a_weakref_callback_prints_nothing_and_is_raised_later(capfd, monkeypatch):
    """A signal that lands in a weakref callback (the import system's module-lock clean-up: seen once in CI as an
    ``Exception ignored in: <function _get_module_lock.<locals>.cb>`` traceback above the one line) is dropped
    silently there and raised by ``check()``, where the task can unwind."""
    import sys
    import types
    import weakref

    from suittrack.interrupt import Interrupted, check, install_unwinding

    class Target:
        pass

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    hook = sys.unraisablehook
    try:
        install_unwinding()
        target = Target()

        def callback(_ref):
            os.kill(os.getpid(), signal.SIGTERM)  # the handler raises Interrupted inside the callback
            time.sleep(0.5)

        ref = weakref.ref(target, callback)
        del target  # the callback runs: Python cannot propagate its exception
        assert ref() is None
        assert "Exception ignored" not in capfd.readouterr().err
        with pytest.raises(Interrupted) as info:
            check()
        assert info.value.code == 143
        # the work phase's hook: an unraisable Interrupted is dropped, anything else goes to the default hook
        passed_on = []
        monkeypatch.setattr(sys, "__unraisablehook__", passed_on.append)
        for exc in (Interrupted(signal.SIGTERM), ValueError("other")):
            sys.unraisablehook(types.SimpleNamespace(exc_type=type(exc), exc_value=exc, object=callback))
        assert [type(u.exc_value) for u in passed_on] == [ValueError]
    finally:
        sys.unraisablehook = hook
        for s, h in saved.items():
            signal.signal(s, h)
