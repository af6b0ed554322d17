"""Layers only point down (experiments -> synth -> suittrack): no module of ``suittrack/`` imports ``synth`` or
``experiments``, none imports the generator's GL stack (the ``synth`` extra), and ``synth`` never imports
``experiments``. Every ``import`` statement counts, also those inside functions or under ``TYPE_CHECKING``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import suittrack
import synth
from suittrack.extras import EXTRAS

ROOT = Path(suittrack.__file__).resolve().parent.parent
FORBIDDEN = {
    "suittrack": {"synth", "experiments", *EXTRAS["synth"], *EXTRAS["motions"]},
    "synth": {"experiments"},
}


def imported_modules(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """``(line, module)`` of every import statement in the file (relative imports resolved against ``root``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = path.relative_to(root).parent.parts
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # from . import x / from ..a import b: inside the package itself
                base = package[: len(package) - node.level + 1]
                found.append((node.lineno, ".".join([*base, node.module or ""]).strip(".")))
            else:
                found.append((node.lineno, node.module or ""))
    return found


def upward_edges(package: str, root: Path = ROOT) -> list[str]:
    """``file:line imports module`` for every import of ``package``'s modules that points up or into an extra."""
    bad = []
    for path in sorted((root / package).rglob("*.py")):
        for line, module in imported_modules(path, root):
            if module.split(".")[0] in FORBIDDEN[package]:
                bad.append(f"{path.relative_to(root).as_posix()}:{line} imports {module}")
    return bad


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_or_extra_imports(package):
    files = list((ROOT / package).rglob("*.py"))
    assert len(files) > (40 if package == "suittrack" else 8), "the walk found the package's modules"
    assert upward_edges(package) == []


def test_the_walk_sees_imports_inside_functions(tmp_path):
    (tmp_path / "suittrack" / "io").mkdir(parents=True)
    (tmp_path / "suittrack" / "ok.py").write_text("import numpy\nfrom suittrack.errors import SuitTrackError\n")
    mod = tmp_path / "suittrack" / "io" / "probe.py"
    mod.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import experiments.run\n"
        "def f():\n    from synth.render import capture_renderer\n    import OpenGL.GL as gl\n"
        "    from .. import errors\n    from . import dataset\n"
    )
    assert upward_edges("suittrack", tmp_path) == [
        "suittrack/io/probe.py:3 imports experiments.run",
        "suittrack/io/probe.py:5 imports synth.render",
        "suittrack/io/probe.py:6 imports OpenGL.GL",
    ]
    assert {(7, "suittrack"), (8, "suittrack.io")} <= set(imported_modules(mod, tmp_path))


def test_synth_is_beside_suittrack():
    assert Path(synth.__file__).resolve().parent.parent == ROOT
