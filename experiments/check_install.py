"""The tracking install, checked as a user gets it: ``pip install .`` (non-editable, no extras) into a fresh venv.

    python -m experiments.check_install [--venv DIR] [--frames 5] [--keep]

1. Renders a small capture with this interpreter's generator (it needs the ``synth`` extra here): paper_walk's first
   ``--frames`` frames, ring5, 640x480; the capture folder keeps only ``calibration.toml`` and ``frames/`` (a real
   recording's), the body model and the true first pose go beside it as ``model=`` and ``init=`` files.
2. Creates the venv, installs ``torch==2.13.0`` first (pinned: pip never resolves another torch), then a copy of this
   checkout's files (``pip install <copy>``, not ``-e``), without extras.
3. Asserts that ``pip list`` has none of the generator's packages (PyOpenGL, pyrender, trimesh, pybullet), that
   ``suittrack`` imports from the venv's site-packages with its Hydra configs there, that ``suittrack-synth`` and
   ``suittrack-acquire`` say in one ``error:`` line to install ``suittrack[synth]``.
4. Runs the venv's ``suittrack-track`` on the capture (``PYTHONPATH`` unset, outside the checkout) and prints the
   MPJPE of its poses against the truth, beside the same run of this interpreter's ``suittrack-track``.

Prints one line per step; a failed check is one ``error:`` line and exit status 1.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from suittrack.io.run_folder import load_run

ROOT = Path(__file__).resolve().parents[1]
GL_PACKAGES = ("pyopengl", "pyopengl-accelerate", "pyrender", "pyrender-maintained", "trimesh", "pybullet")
"""Distributions (normalised names) the tracking install must not pull."""


class CheckFailed(Exception):
    """One check of the install failed; the message says which and what was seen."""


def render_capture(folder: Path, frames: int) -> tuple[Path, Path, Path]:
    """Render the capture into ``folder``; returns ``(capture folder, model body.json, init npz)``."""
    from hydra import compose, initialize_config_dir

    from suittrack.hydra_app import CONFIG_DIR
    from synth.generate import generate

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="synth", overrides=[f"frames={frames}", f"out={folder / 'dataset'}", "progress=false"]
        )
    dataset = Path(generate(cfg))
    capture = folder / "capture"
    capture.mkdir()
    shutil.copy(dataset / "calibration.toml", capture)
    shutil.copytree(dataset / "frames", capture / "frames")
    model = shutil.copy(dataset / "body.json", folder / "model.json")
    gt = np.load(dataset / "gt.npz")
    np.savez(folder / "pose0.npz", pose=gt["pose"][0])
    return capture, Path(model), folder / "pose0.npz"


def source_copy(dst: Path) -> Path:
    """The checkout's tracked and untracked-not-ignored files copied to ``dst`` (pip builds there, not here)."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / name)
    return dst


def run(
    cmd: list[str | os.PathLike], cwd: Path, timeout: float = 1800, isolated: bool = True
) -> subprocess.CompletedProcess:
    """Run ``cmd``, output captured; ``isolated``: without ``PYTHONPATH`` (so without this checkout)."""
    env = {k: v for k, v in os.environ.items() if not (isolated and k == "PYTHONPATH")}
    return subprocess.run(
        [str(c) for c in cmd], check=False, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def checked(r: subprocess.CompletedProcess, what: str) -> subprocess.CompletedProcess:
    """``r`` when it exited 0; else :class:`CheckFailed` with the last line of its output."""
    if r.returncode != 0:
        tail = (r.stderr.strip() or r.stdout.strip() or "no output").splitlines()[-1]
        raise CheckFailed(f"{what}: exit status {r.returncode}: {tail}")
    return r


def install(venv: Path, work: Path) -> float:
    """Create ``venv`` and install torch==2.13.0, then the package without extras; returns the seconds taken."""
    start = time.perf_counter()
    checked(run([sys.executable, "-m", "venv", venv], work), "python -m venv")
    pip = [venv / "bin" / "python", "-m", "pip", "install", "-q"]
    checked(run([*pip, "torch==2.13.0"], work), "pip install torch==2.13.0")
    checked(run([*pip, source_copy(work / "src")], work), "pip install . (non-editable, no extras)")
    return time.perf_counter() - start


def check_packages(venv: Path, work: Path) -> int:
    """Raise :class:`CheckFailed` when ``pip list`` has a GL package; returns the number of distributions."""
    r = checked(run([venv / "bin" / "python", "-m", "pip", "list", "--format=json"], work), "pip list")
    names = {d["name"].lower().replace("_", "-") for d in json.loads(r.stdout)}
    found = sorted(names & set(GL_PACKAGES))
    if found:
        raise CheckFailed(f"the tracking install pulled {', '.join(found)}")
    if "suittrack" not in names or "torch" not in names:
        raise CheckFailed(f"pip list has no suittrack or torch: {sorted(names)}")
    return len(names)


def check_layout(venv: Path, work: Path) -> str:
    """The installed package: imported from the venv (not the checkout), with its configs; returns its folder."""
    code = (
        "import suittrack, suittrack.hydra_app as h; "
        "print(suittrack.__file__); print(len(list(h.CONFIG_DIR.rglob('*.yaml'))))"
    )
    out = checked(run([venv / "bin" / "python", "-c", code], work), "import suittrack").stdout.split()
    where, n_yaml = Path(out[0]).parent, int(out[1])
    if ROOT in where.parents or "site-packages" not in where.parts:
        raise CheckFailed(f"suittrack imports from {where}, not from the venv's site-packages")
    expected = len(list((ROOT / "suittrack" / "configs").rglob("*.yaml")))
    if n_yaml != expected:
        raise CheckFailed(f"the installed package has {n_yaml} config files, the checkout {expected}")
    return f"{where} ({n_yaml} config files)"


def check_extra_errors(venv: Path, work: Path, capture: Path) -> list[str]:
    """``suittrack-synth`` and ``suittrack-acquire`` without the extra: one ``error:`` line naming it each."""
    lines = []
    for cmd in (
        ["suittrack-synth", "frames=1", f"out={work / 'synth_out'}"],
        ["suittrack-acquire", f"data={capture}", f"out={work / 'acq.json'}", "progress=false"],
    ):
        r = run([venv / "bin" / cmd[0], *cmd[1:]], work)
        text = [line for line in (r.stdout + r.stderr).splitlines() if line.strip()]
        if r.returncode == 0 or len(text) != 1 or "pip install 'suittrack[synth]'" not in text[0]:
            raise CheckFailed(f"{cmd[0]} without the synth extra: exit {r.returncode}, output {text}")
        lines.append(f"{cmd[0]}: {text[0]}")
    return lines


def track(
    app: list[str | os.PathLike], work: Path, capture: Path, model: Path, init: Path, out: Path, isolated: bool = True
) -> tuple[str, np.ndarray]:
    """Run ``app`` (a ``suittrack-track`` command) on the capture; returns its summary line and the joints
    ``(T, 14, 3)``."""
    r = checked(
        run(
            [*app, f"data={capture}", f"out={out}", f"model={model}", f"init={init}", "progress=false", "video=false"],
            work,
            isolated=isolated,
        ),
        "suittrack-track",
    )
    summary = (r.stdout.strip() or r.stderr.strip()).splitlines()[-1]
    return summary, load_run(out).joints


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--venv", type=Path, help="where to create the venv (default: a temporary folder)")
    ap.add_argument("--frames", type=int, default=5, help="frames of the capture (default 5)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="suittrack-install-"))
    try:
        report(work, args.venv or work / "venv", args.frames)
    except (CheckFailed, subprocess.TimeoutExpired) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


def report(work: Path, venv: Path, frames: int) -> None:
    """The checks of the module docstring, one printed line each."""
    capture, model, init = render_capture(work, frames)
    gt = np.load(work / "dataset" / "gt.npz")["joints"]
    print(
        f"capture: {capture} ({frames} frames, {len(list((capture / 'frames').iterdir()))} cameras; "
        f"{sorted(p.name for p in capture.iterdir())})"
    )
    seconds = install(venv, work)
    print(f"install: {venv}: torch==2.13.0, then pip install . without extras, {seconds:.0f} s")
    print(f"pip list: {check_packages(venv, work)} distributions, none of {', '.join(GL_PACKAGES)}")
    print(f"suittrack: {check_layout(venv, work)}")
    for line in check_extra_errors(venv, work, capture):
        print(line)
    results = {}
    here = [
        sys.executable,
        "-c",
        "from suittrack.apps.track import main; main()",
    ]  # this checkout, as PYTHONPATH has it
    for name, app in (("tracking install", [venv / "bin" / "suittrack-track"]), ("this environment", here)):
        summary, joints = track(
            app, work, capture, model, init, work / f"track_{len(results)}", isolated=name != "this environment"
        )
        results[name] = joints
        mpjpe = np.linalg.norm(joints - gt[: len(joints)], axis=-1).mean() * 1000
        print(f"suittrack-track ({name}): MPJPE {mpjpe:.3f} mm over {len(joints)} frames; {summary}")
    a, b = results.values()
    print(f"joints of the two installs differ by at most {np.abs(a - b).max() * 1000:.2e} mm")


if __name__ == "__main__":
    main()
