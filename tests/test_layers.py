"""Layers only point down.

Between the packages (experiments -> synth -> suittrack): no module of ``suittrack/`` imports ``synth`` or
``experiments``, none imports the generator's GL stack (the ``synth`` extra), and ``synth`` never imports
``experiments``.

Inside ``suittrack/``: its subpackages and top-level modules (the *units*) sit in the declared order
:data:`LAYERS`, lowest first; a unit imports only units of lower layers (never one of its own layer, never one
above), so the unit graph has no cycle. Every ``import`` statement counts, also those inside functions (a lazy
import that breaks an import-time cycle is still an edge) or under ``TYPE_CHECKING``. The few edges still against
the order are listed, each with its reason and the fix, in :data:`PENDING`; a test fails once one is gone, so the
list only shrinks. ``python -m tests.test_layers`` prints the graph.
"""

from __future__ import annotations

import ast
from collections import defaultdict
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


LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("interrupt",),
    ("suittrack",),  # the package's __init__ (its __version__)
    ("files",),
    ("compiled",),
    ("edges", "geometry", "solve"),
    ("body",),
    ("acquire",),
    ("track",),
    ("eval", "initialize"),
    ("io",),
    ("calibrate", "sequence"),
    ("config_check",),
    ("hydra_app",),
    ("extras",),
    ("apps",),
    ("cli",),
)
"""The units of ``suittrack/``, lowest layer first: the package's ``__init__`` (``suittrack``), its top-level
modules and its subpackages."""

PENDING: dict[tuple[str, str], str] = {}
"""Edges against :data:`LAYERS` not fixed yet: ``(from, to)`` and why."""


def units(root: Path = ROOT) -> set[str]:
    """The units under ``root/suittrack``: ``suittrack`` (its ``__init__``), each top-level module, each subpackage."""
    pkg = root / "suittrack"
    found = {"suittrack"}
    found |= {p.stem for p in pkg.glob("*.py") if p.name != "__init__.py"}
    found |= {p.name for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    return found


def unit_of_file(path: Path, root: Path = ROOT) -> str:
    """The unit a file of ``suittrack/`` belongs to."""
    parts = path.relative_to(root / "suittrack").parts
    return "suittrack" if parts == ("__init__.py",) else parts[0].removesuffix(".py")


def unit_edges(root: Path = ROOT) -> dict[tuple[str, str], list[str]]:
    """``{(from unit, to unit): ["file:line", ...]}`` for every import between two different units of suittrack."""
    known = units(root)
    edges: dict[tuple[str, str], list[str]] = defaultdict(list)
    for path in sorted((root / "suittrack").rglob("*.py")):
        src = unit_of_file(path, root)
        tree = ast.parse(path.read_text(), filename=str(path))
        package = path.relative_to(root).parent.parts
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                module = node.module or ""
                if node.level:
                    module = ".".join([*package[: len(package) - node.level + 1], module]).strip(".")
                # ``from suittrack import compiled`` names a unit; ``from suittrack import __version__`` the root
                targets = [f"{module}.{a.name}" for a in node.names] if module == "suittrack" else [module]
            for target in targets:
                parts = target.split(".")
                if parts[0] != "suittrack":
                    continue
                dst = parts[1] if len(parts) > 1 and parts[1] in known else "suittrack"
                if dst != src:
                    edges[(src, dst)].append(f"{path.relative_to(root).as_posix()}:{node.lineno}")
    return dict(edges)


def layer_of() -> dict[str, int]:
    """Each declared unit's layer index (0 the lowest)."""
    return {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def graph_text(edges: dict[tuple[str, str], list[str]]) -> str:
    """The unit graph, one line per unit from the top layer down: ``[layer] unit -> imported units``."""
    level = layer_of()
    out = defaultdict(set)
    for a, b in edges:
        out[a].add(b)
    lines = []
    for unit in sorted(level, key=lambda u: (-level[u], u)):
        deps = sorted(out.get(unit, ()), key=lambda u: (-level.get(u, -1), u))
        marked = [d + (" (PENDING)" if (unit, d) in PENDING else "") for d in deps]
        lines.append(f"[{level[unit]:2d}] {unit} -> {', '.join(marked) or '-'}")
    return "\n".join(lines)


def cycles(edges: dict[tuple[str, str], list[str]]) -> list[list[str]]:
    """The strongly connected components of more than one unit (Tarjan's algorithm), each sorted."""
    graph = defaultdict(set)
    for a, b in edges:
        graph[a].add(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def against_layers(edges: dict[tuple[str, str], list[str]]) -> list[str]:
    """``from -> to (file:line, ...)`` for every edge to a unit of the same or a higher layer, not in PENDING."""
    level = layer_of()
    return [
        f"{a} [{level[a]}] -> {b} [{level[b]}] ({', '.join(where)})"
        for (a, b), where in sorted(edges.items())
        if level[b] >= level[a] and (a, b) not in PENDING
    ]


def test_every_unit_has_one_layer():
    declared = [unit for layer in LAYERS for unit in layer]
    assert len(declared) == len(set(declared)), "a unit is declared twice"
    assert set(declared) == units(), "LAYERS lists exactly the units of suittrack/ (place a new one)"


def test_imports_point_down_and_form_no_cycle():
    edges = unit_edges()
    print(graph_text(edges))
    assert against_layers(edges) == [], graph_text(edges)
    assert cycles({e: w for e, w in edges.items() if e not in PENDING}) == [], graph_text(edges)


def test_pending_edges_still_exist():
    """Once a pending edge is fixed, delete it from PENDING (the list only shrinks)."""
    edges = unit_edges()
    level = layer_of()
    for a, b in PENDING:
        assert (a, b) in edges, f"{a} -> {b} is gone: remove it from PENDING"
        assert level[b] >= level[a], f"{a} -> {b} points down: remove it from PENDING"


def test_the_unit_walk_sees_lazy_relative_and_root_imports(tmp_path):
    (tmp_path / "suittrack" / "body").mkdir(parents=True)
    (tmp_path / "suittrack" / "io").mkdir()
    for path in ("__init__.py", "errors.py", "body/__init__.py", "io/__init__.py"):
        (tmp_path / "suittrack" / path).write_text("")
    (tmp_path / "suittrack" / "body" / "probe.py").write_text(
        "from suittrack import __version__, errors\nfrom . import other\n"
        "def f():\n    from ..io import reader\n    import suittrack.io.output\n"
    )
    assert units(tmp_path) == {"suittrack", "errors", "body", "io"}
    assert unit_edges(tmp_path) == {
        ("body", "suittrack"): ["suittrack/body/probe.py:1"],
        ("body", "errors"): ["suittrack/body/probe.py:1"],
        ("body", "io"): ["suittrack/body/probe.py:4", "suittrack/body/probe.py:5"],
    }
    assert cycles({("a", "b"): [], ("b", "c"): [], ("c", "a"): [], ("c", "d"): []}) == [["a", "b", "c"]]


if __name__ == "__main__":
    print(graph_text(unit_edges()))
