"""The optional extras: the tracking library imports and reports cleanly without the generator's GL stack
(trimesh, pyrender, PyOpenGL: the ``synth`` extra) and pybullet, and a feature that needs them says which
``pip install`` brings them. The packages are hidden from a fresh interpreter by an import hook."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
import yaml

from suittrack.acquire.pipeline import AcquireConfig
from suittrack.errors import SuitTrackError
from suittrack.extras import MissingExtraError, missing_modules, require_extra, resolve_object
from suittrack.hydra_app import CONFIG_DIR

HIDE = """
import importlib.abc, sys
class _Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"trimesh", "pyrender", "OpenGL", "pybullet", "pybullet_data"}:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _Hide())
"""


def run_hidden(code: str, cwd) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter in which the ``synth`` and ``motions`` extras are not installed."""
    return subprocess.run(
        [sys.executable, "-c", HIDE + textwrap.dedent(code)],
        check=False,
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def one_error_line(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [line for line in (r.stdout + r.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


def test_every_library_module_imports_without_the_extras(tmp_path):
    r = run_hidden(
        """
        import importlib, pkgutil
        import suittrack
        from suittrack.extras import missing_modules
        assert missing_modules("synth") == ["trimesh", "pyrender", "OpenGL"], missing_modules("synth")
        names = [m.name for m in pkgutil.walk_packages(suittrack.__path__, "suittrack.")]
        for name in names:
            importlib.import_module(name)
        assert not {"trimesh", "pyrender", "OpenGL", "pybullet"} & set(sys.modules)
        print(len(names))
    """,
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.split()[-1]) > 50  # the walk reached the whole package


def test_acquire_without_the_synth_extra_is_one_error_line(tiny_dataset, tmp_path):
    out = tmp_path / "model.json"
    r = run_hidden(
        f"""
        sys.argv = ["suittrack-acquire", "data={tiny_dataset}", "out={out}", "progress=false"]
        from suittrack.apps.acquire import main
        main()
    """,
        tmp_path,
    )
    line = one_error_line(r)
    assert line.startswith("error: acquire.debias_renderer=synth.render.capture_renderer: cannot import synth.render")
    assert "pip install 'suittrack[synth]'" in line and "acquire.debias_passes=0" in line
    assert not out.exists() and not list(tmp_path.glob(".tmp-*"))


@pytest.mark.parametrize(
    "module, command", [("synth.console", "suittrack-synth"), ("experiments.console", "suittrack-run")]
)
def test_generator_apps_without_the_synth_extra_are_one_error_line(module, command, tmp_path):
    r = run_hidden(
        f"""
        sys.argv = ["{command}", "frames=1", "out={tmp_path / "out"}"]
        from {module} import main
        main()
    """,
        tmp_path,
    )
    assert one_error_line(r) == (
        f"error: {command} needs the 'synth' extra (trimesh, pyrender, OpenGL not "
        "installed): pip install 'suittrack[synth]'"
    )
    assert not (tmp_path / "out").exists()


def test_extras_of_this_install():
    assert missing_modules("synth") == []  # the tests render: the dev install has the extra
    require_extra("synth", "the tests")
    with pytest.raises(ValueError, match="unknown extra 'gl'"):
        missing_modules("gl")


def test_resolve_object():
    import os.path

    assert resolve_object("os.path.join", "key") is os.path.join
    with pytest.raises(SuitTrackError, match=r"^key=os.path.nope: module os.path has no nope; turn it off$"):
        resolve_object("os.path.nope", "key", hint="turn it off")
    with pytest.raises(SuitTrackError, match=r"^key=join: expected a dotted path module.name$"):
        resolve_object("join", "key")
    with pytest.raises(
        MissingExtraError,
        match=r"^key=no_such_pkg.f: cannot import no_such_pkg \(No module named "
        r"'no_such_pkg'\): pip install 'suittrack\[synth\]'$",
    ):
        resolve_object("no_such_pkg.f", "key", extra="synth")


def test_debias_renderer_option():
    doc = yaml.safe_load((CONFIG_DIR / "acquire" / "default.yaml").read_text())
    assert doc["debias_renderer"] == AcquireConfig().debias_renderer == "synth.render.capture_renderer"
    assert AcquireConfig.from_dict({"debias_renderer": "my.lab.renderer"}).debias_renderer == "my.lab.renderer"
    for bad in ("renderer", 3, ""):
        with pytest.raises(SuitTrackError, match="^acquire.debias_renderer: expected a dotted path"):
            AcquireConfig.from_dict({"debias_renderer": bad})
