"""Suite-level comparison (issue 19 §3): f(x0) in summary.json, the target ladder, runtime ECDF,
ERT, leaderboard and noise floor (analysis/suite.py), and ``+experiment=suite`` end to end."""
from __future__ import annotations

import json

from conftest import compose_cfg

from surge_bench.records import Recorder, strip_timing
from surge_bench.run import build, run


def test_f_x0_is_recorded_and_the_records_are_unchanged(tmp_path):
    cfg = compose_cfg(["optimizer=cmaes", "objective=rosenbrock", "seed=2", "generations=3"])
    summary = run(cfg, tmp_path / "run")
    objective, optimizer = build(cfg)
    assert summary["f_x0"] == float(objective.evaluate(objective.space.x0[None])[0]) > summary["final_bsf"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["f_x0"] == summary["f_x0"]
    # the same loop without f(x0): generations.csv and population.csv byte for byte (timings aside)
    recorder = Recorder(tmp_path / "plain", objective.space, {})
    for g in range(3):
        recorder.write(g, optimizer.step(objective, g))
    assert strip_timing(tmp_path / "run" / "generations.csv") == strip_timing(tmp_path / "plain" / "generations.csv")
    assert (tmp_path / "run" / "population.csv").read_bytes() == (tmp_path / "plain" / "population.csv").read_bytes()
