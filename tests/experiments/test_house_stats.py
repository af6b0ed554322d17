"""experiments.house_stats: function lengths from the AST, file lengths as ``wc -l`` counts them."""

import shutil
import subprocess

import pytest

from experiments.house_stats import file_lengths, function_lengths, main

SOURCE = '''"""A module."""


def outer(x):
    """Three lines of body."""

    def inner(y):
        return y

    return inner(x)


class Box:
    @staticmethod
    def size():
        return 1
'''


@pytest.fixture()
def package(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text(SOURCE)
    (root / "sub" / "b.py").write_text("x = 1\ny = 2")  # no newline at the end: wc counts one line
    return root


def test_function_lengths_are_def_to_last_line_nested_and_methods_included(package):
    found = {f.name: (f.path, f.line, f.lines) for f in function_lengths(package)}
    assert found == {
        "outer": ("pkg/a.py", 4, 7),
        "outer.inner": ("pkg/a.py", 7, 2),
        "Box.size": ("pkg/a.py", 15, 2),  # the def line, not the decorator's
    }
    # longest first, ties in file and line order
    assert [f.name for f in function_lengths(package)] == ["outer", "outer.inner", "Box.size"]


@pytest.mark.skipif(shutil.which("wc") is None, reason="no wc")
def test_file_lengths_equal_wc(package):
    sizes = dict(file_lengths(package))
    for rel, n in sizes.items():
        out = subprocess.run(["wc", "-l", str(package.parent / rel)], capture_output=True, text=True, check=True)
        assert int(out.stdout.split()[0]) == n
    assert list(sizes) == ["pkg/a.py", "pkg/sub/b.py"] and sizes["pkg/sub/b.py"] == 1


def test_main_prints_two_tables(package, capsys):
    main([str(package), "--functions", "2", "--files", "1"])
    out = capsys.readouterr().out
    assert "| `pkg/a.py:4` outer | 7 |" in out and "| `pkg/a.py:7` outer.inner | 2 |" in out
    assert "Box.size" not in out and "| `pkg/a.py` | 16 |" in out and "b.py" not in out


def test_a_missing_root_is_one_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "none")])
    assert exc.value.code == 2 and capsys.readouterr().err.startswith("error: root=")
