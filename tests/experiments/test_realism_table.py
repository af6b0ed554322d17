"""Every row of experiments/realism_table.py composes into a valid suittrack-run config whose render section builds a
RenderConfig with the row's effects on."""

import pytest
from hydra import compose, initialize_config_dir

from experiments.realism_table import ROWS
from suittrack.hydra_app import CONFIG_DIR
from synth.render import RenderConfig


@pytest.mark.parametrize("experiment", ["paper_acquire"])  # paper_walk and its capture section
def test_rows_compose(experiment):
    assert len({r.name for r in ROWS}) == len(ROWS)
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        for row in ROWS:
            cfg = compose(config_name="run", overrides=[f"experiment={experiment}", *row.overrides])
            render = RenderConfig(**cfg.render)
            for override in row.overrides:
                key, value = override.split("=")
                if key.startswith("render."):
                    assert str(getattr(render, key.split(".")[1])) == value, (row.name, override)
