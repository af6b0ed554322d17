# make demo   paper_walk end to end: render 100 frames x 5 views, track, metrics, plots, overlay video (outputs/paper_walk)
# make test   run the test suite (fast tests; `make test-slow` for the long ones)
# make lint   ruff format --check, ruff check (pyproject's [tool.ruff]) and mypy on suittrack/ ([tool.mypy]); all three
#             run, and it fails if any did
# make bench  generation speed benchmark
VENV := .venv
BIN := $(VENV)/bin
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup demo test test-slow lint bench clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	scripts/setup.sh

setup: $(VENV)/.installed

demo: setup
	$(BIN)/suittrack-run experiment=paper_walk out=outputs/paper_walk overwrite=true
	$(BIN)/suittrack-export run=outputs/paper_walk/track format=[bvh,trc,csv,c3d,markerset,toml] out=outputs/paper_walk/exports overwrite=true

test: setup
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

lint: setup
	@status=0; \
	echo "ruff format --check ."; $(BIN)/ruff format --check . || status=1; \
	echo "ruff check ."; $(BIN)/ruff check . || status=1; \
	echo "mypy suittrack"; $(BIN)/mypy suittrack || status=1; \
	exit $$status

bench: setup
	$(BIN)/python -m experiments.bench_synth
	$(BIN)/python -m experiments.bench_tracker --batch 1 4

clean:
	rm -rf data outputs multirun .pytest_cache
