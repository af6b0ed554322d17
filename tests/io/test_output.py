"""Output folders never cost the user data: the checks before work, the marker, atomic replacement, concurrent writers,
and ``suittrack-track`` refusing ``out=`` at, inside or above its dataset with the dataset left intact."""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from suittrack.errors import SuitTrackError
from suittrack.files import atomic_file, atomic_files
from suittrack.io.output import MARKER, check_output_file, check_output_folder, is_output_of, write_folder

APP = str(Path(sys.executable).with_name("suittrack-track"))


def _digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _written(out: Path, command: str = "track", text: str = "a", **kw) -> Path:
    with write_folder(out, command, **kw) as tmp:
        (tmp / "file.txt").write_text(text)
    return out


def test_write_folder_marks_and_renames(tmp_path):
    out = _written(tmp_path / "run")
    assert (out / "file.txt").read_text() == "a" and (out / MARKER).is_file()
    assert is_output_of(out, "track") and not is_output_of(out, "synth")
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary sibling left


def test_replace_only_a_previous_output_of_the_same_command(tmp_path):
    out = _written(tmp_path / "run")
    with pytest.raises(SuitTrackError, match="already exists"):
        _written(out, text="b")
    _written(out, text="b", overwrite=True)
    assert (out / "file.txt").read_text() == "b"
    with pytest.raises(SuitTrackError, match="not a finished suittrack-synth output"):
        _written(out, "synth", overwrite=True)
    user = tmp_path / "mine"
    user.mkdir()
    (user / "thesis.tex").write_text("years of work")
    with pytest.raises(SuitTrackError, match="not a finished suittrack-track output"):
        _written(user, overwrite=True)
    assert (user / "thesis.tex").read_text() == "years of work"


def test_an_empty_folder_is_used(tmp_path):
    (tmp_path / "empty").mkdir()
    assert (_written(tmp_path / "empty") / "file.txt").is_file()


@pytest.mark.parametrize(
    "where, needle",
    [
        ("same", "is the input"),
        ("inside", "is inside the input"),
        ("parent", "contains the input"),
        ("grandparent", "contains the input"),
    ],
)
def test_out_against_the_input(tmp_path, where, needle):
    data = tmp_path / "a" / "data"
    data.mkdir(parents=True)
    out = {"same": data, "inside": data / "out", "parent": data.parent, "grandparent": tmp_path}[where]
    with pytest.raises(SuitTrackError, match=needle):
        check_output_folder(out, "track", [data], overwrite=True)


def test_out_a_file_or_under_a_file_or_read_only(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(SuitTrackError, match="exists and is not a folder"):
        check_output_folder(f, "track")
    with pytest.raises(SuitTrackError, match="is a file, not a folder"):
        check_output_folder(f / "sub" / "out", "track")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(SuitTrackError, match="not writable"):
            check_output_folder(ro / "out", "track")


def test_a_failure_inside_leaves_nothing(tmp_path):
    out = _written(tmp_path / "run")
    with pytest.raises(RuntimeError), write_folder(out, "track", overwrite=True) as tmp:
        (tmp / "file.txt").write_text("half")
        raise RuntimeError("boom")
    assert (out / "file.txt").read_text() == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_concurrent_writer_loses_cleanly(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(SuitTrackError, match="already exists"), write_folder(out, "synth") as tmp:
        (tmp / "file.txt").write_text("first")
        _written(out, "synth", text="second")  # another process finishes meanwhile
    assert (out / "file.txt").read_text() == "second"


def test_os_errors_are_one_line(tmp_path, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "x"))

    with (
        pytest.raises(SuitTrackError, match="no space left on device; nothing was written"),
        write_folder(tmp_path / "run", "track") as tmp,
    ):
        monkeypatch.setattr(Path, "write_text", full)
        (tmp / "file.txt").write_text("x")
    monkeypatch.undo()
    assert not (tmp_path / "run").exists() and list(tmp_path.iterdir()) == []


def test_output_file(tmp_path):
    body = tmp_path / "model.json"
    body.write_text('{"format": "suittrack-body/1"}')
    with pytest.raises(SuitTrackError, match="already exists"):
        check_output_file(body, "suittrack-body/")
    assert check_output_file(body, "suittrack-body/", overwrite=True) == body
    other = tmp_path / "notes.json"
    other.write_text('{"mine": 1}')
    with pytest.raises(SuitTrackError, match="is not a suittrack-body file"):
        check_output_file(other, "suittrack-body/", overwrite=True)
    with pytest.raises(SuitTrackError, match="is an input"):
        check_output_file(other, "suittrack-body/", [other], overwrite=True)
    with pytest.raises(SuitTrackError, match="is a folder"):
        check_output_file(tmp_path, "suittrack-body/")


def test_output_file_inside_an_input_or_judged_by_its_own_test(tmp_path):
    data = tmp_path / "capture"
    data.mkdir()
    with pytest.raises(SuitTrackError, match="is inside the input"):
        check_output_file(data / "rig.toml", "suittrack-calibrate", inputs=[data])
    toml = tmp_path / "rig.toml"
    toml.write_text("[metadata]\n")
    with pytest.raises(SuitTrackError, match="is not a suittrack-calibrate file"):
        check_output_file(toml, "suittrack-calibrate", overwrite=True, is_ours=lambda p: "generator" in p.read_text())
    toml.write_text('[metadata]\ngenerator = "suittrack-calibrate"\n')
    assert check_output_file(toml, "x", overwrite=True, is_ours=lambda p: "generator" in p.read_text()) == toml


def test_atomic_files_all_or_none(tmp_path):
    old = tmp_path / "a.txt"
    old.write_text("old")
    with pytest.raises(RuntimeError), atomic_files([old, tmp_path / "sub" / "b.csv"]) as tmps:
        assert all(t.parent == p.parent and t.suffix == p.suffix for p, t in tmps.items())  # siblings, same extension
        for t in tmps.values():
            t.write_text("new")
        raise RuntimeError("a writer failed after writing both")
    assert old.read_text() == "old" and not (tmp_path / "sub" / "b.csv").exists()
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["a.txt"]  # no temporary left
    with atomic_files([old, tmp_path / "sub" / "b.csv"]) as tmps:
        for p, t in tmps.items():
            t.write_text(p.name)
    assert old.read_text() == "a.txt" and (tmp_path / "sub" / "b.csv").read_text() == "b.csv"
    with pytest.raises(FileNotFoundError), atomic_files([tmp_path / "c.txt"]):  # a writer that wrote nothing
        pass
    assert not (tmp_path / "c.txt").exists()


def test_atomic_file_keeps_or_sets_the_extension(tmp_path):
    with atomic_file(tmp_path / "video", suffix=".mp4") as tmp:
        assert tmp.suffix == ".mp4" and tmp.name.startswith(".video.tmp-")
        tmp.write_bytes(b"x")
    assert (tmp_path / "video").read_bytes() == b"x" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("where", ["same", "parent"])
def test_track_refuses_out_at_or_above_its_data_before_tracking(tmp_path, tiny_dataset, where):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(tiny_dataset, data)
    before = _digest(data)
    out = data if where == "same" else tmp_path
    for overwrite in ("false", "true"):
        res = subprocess.run(
            [APP, f"data={data}", f"out={out}", f"overwrite={overwrite}", "progress=false"],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode != 0
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: out=") and "input" in lines[0], res.stderr
    assert _digest(data) == before
