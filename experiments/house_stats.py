"""The longest functions and the largest files of a package (issue 18: "functions a reader can hold").

    python -m experiments.house_stats [ROOT=suittrack] [--functions 15] [--files 10]

Function lengths are measured with :mod:`ast`: from the ``def`` line (decorators excluded) to the function's last
line, docstring and comments included; nested functions are counted on their own as well as inside their parent.
File lengths are ``wc -l`` style: the number of newline characters. Prints two Markdown tables.
"""

from __future__ import annotations

import argparse
import ast
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FunctionLength", "file_lengths", "function_lengths", "main"]


@dataclass(frozen=True)
class FunctionLength:
    """One function or method: its file, qualified name (``Class.method``, ``outer.inner``), first line and length."""

    path: str
    name: str
    line: int
    lines: int


def _walk(node: ast.AST, path: str, prefix: str) -> list[FunctionLength]:
    """Every function under ``node`` with its qualified name."""
    out: list[FunctionLength] = []
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            name = prefix + child.name
            end = child.end_lineno if child.end_lineno is not None else child.lineno
            out.append(FunctionLength(path, name, child.lineno, end - child.lineno + 1))
            out += _walk(child, path, name + ".")
        elif isinstance(child, ast.ClassDef):
            out += _walk(child, path, prefix + child.name + ".")
        else:
            out += _walk(child, path, prefix)
    return out


def function_lengths(root: Path) -> list[FunctionLength]:
    """Every function in the ``.py`` files under ``root``, longest first (ties by path and line)."""
    found: list[FunctionLength] = []
    for file in sorted(root.rglob("*.py")):
        rel = str(file.relative_to(root.parent))
        found += _walk(ast.parse(file.read_text(), filename=str(file)), rel, "")
    return sorted(found, key=lambda f: (-f.lines, f.path, f.line))


def file_lengths(root: Path) -> list[tuple[str, int]]:
    """``(path, lines)`` of every ``.py`` file under ``root`` (``wc -l``: newline characters), largest first."""
    sizes = [(str(f.relative_to(root.parent)), f.read_bytes().count(b"\n")) for f in sorted(root.rglob("*.py"))]
    return sorted(sizes, key=lambda s: (-s[1], s[0]))


def main(argv: list[str] | None = None) -> None:
    """Print the ``--functions`` longest functions and ``--files`` largest files under ``root``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default="suittrack", type=Path)
    parser.add_argument("--functions", type=int, default=15)
    parser.add_argument("--files", type=int, default=10)
    args = parser.parse_args(argv)
    root = args.root.resolve()
    if not root.is_dir():
        parser.exit(2, f"error: root={args.root}: not a folder\n")
    print(f"| function ({args.functions} longest under {args.root}) | lines |\n|---|---:|")
    for f in function_lengths(root)[: args.functions]:
        print(f"| `{f.path}:{f.line}` {f.name} | {f.lines} |")
    print(f"\n| file ({args.files} largest under {args.root}) | lines |\n|---|---:|")
    for path, n in file_lengths(root)[: args.files]:
        print(f"| `{path}` | {n} |")


if __name__ == "__main__":
    main()
