# make demo   render a 100-frame, 5-view walking sequence into data/demo (tracking joins it in a later issue)
# make test   run the test suite (fast tests; `make test-slow` for the long ones)
# make bench  generation speed benchmark
VENV := .venv
BIN := $(VENV)/bin
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup demo test test-slow bench clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	scripts/setup.sh

setup: $(VENV)/.installed

demo: setup
	$(BIN)/suittrack-synth motion=walk rig=ring5 frames=100 out=data/demo overwrite=true

test: setup
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

bench: setup
	$(BIN)/python -m experiments.bench_synth

clean:
	rm -rf data outputs multirun .pytest_cache
