"""A failed suittrack-run never changes a finished run it did not replace: its record goes beside it."""

import json

from omegaconf import OmegaConf

from experiments.run import FAILED_SUFFIX, record_failure
from suittrack.errors import SuitTrackError


def test_failure_over_a_finished_run_is_recorded_beside_it(tmp_path):
    out = tmp_path / "walk"
    out.mkdir()
    (out / "experiment.json").write_text(json.dumps({"experiment": "walk", "status": "ok"}))
    before = (out / "experiment.json").read_bytes()
    cfg = OmegaConf.create({"out": str(out), "name": "walk"})
    written = record_failure(cfg, SuitTrackError("out=walk already exists"))
    assert (out / "experiment.json").read_bytes() == before
    assert written == tmp_path / ("walk" + FAILED_SUFFIX)
    assert json.loads(written.read_text())["status"] == "failed"
    fresh = tmp_path / "new"
    assert record_failure(OmegaConf.create({"out": str(fresh), "name": "x"}), SuitTrackError("bad")) == (
        fresh / "experiment.json"
    )
    other = tmp_path / "theirs"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert record_failure(OmegaConf.create({"out": str(other), "name": "x"}), SuitTrackError("bad")) is None
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
