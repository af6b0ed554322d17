#!/usr/bin/env bash
# One-time set-up of a fresh checkout: Debian GL packages for headless rendering, a .venv with torch==2.13.0
# installed before the package (so pip never resolves a CUDA torch), then the package with its extras (dev, synth:
# the generator's trimesh + pyrender + PyOpenGL, motions: pybullet's clips). A tracking-only install is `pip install .`.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
DEB_PKGS="libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6"

missing=""
for p in $DEB_PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  if [ "$(id -u)" = "0" ]; then
    echo "installing Debian packages:$missing"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq --no-install-recommends $missing >/dev/null
  else
    echo "error: missing Debian packages for headless rendering; run: sudo apt-get install -y$missing" >&2
    exit 1
  fi
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q torch==2.13.0
.venv/bin/python -m pip install -q -e ".[dev,synth,motions]"  # synth: the generator's GL stack (make demo and the tests render)
.venv/bin/python -c "import av, av.codec; av.codec.Codec('libx264', 'w')" || { echo "error: PyAV (av, with libx264) does not import after the install; videos cannot be read or written" >&2; exit 1; }
.venv/bin/python -m pip install -q --no-deps aniposelib==0.8.0 && .venv/bin/python -m pip install -q numba toml pandas "numpy==$(.venv/bin/python -c 'import numpy; print(numpy.__version__)')" || echo "warning: aniposelib not installed; tests/acquire/test_triangulation_vs_aniposelib.py will be skipped" >&2  # dev only; --no-deps: it requires opencv-contrib-python (clashes with our -headless) and jax; numpy is kept as installed
.venv/bin/python -m pip install -q "opensim>=4.6" || echo "warning: opensim not installed (no wheel for this Python or platform); the OpenSim checks of tests/io/test_trc.py and test_markerset.py will be skipped" >&2  # dev only
# the tracker's numba kernels compiled into their cache once here, not in the first run (the test suite on a fresh
# machine: 677 s without this, 543 s with it, 2 cores)
PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}" .venv/bin/python -m experiments.warm_kernels || echo "warning: the kernels were not compiled ahead (experiments.warm_kernels failed); the first run compiles them" >&2
touch .venv/.installed
