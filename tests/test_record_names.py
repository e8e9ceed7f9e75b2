"""The analysis names design parameters and cost terms from the records, importing no objective:
summary.json carries each parameter's unit and axis label and each cost term (Objective.describe);
records written before that fall back to the raw name, no label and column order."""
from __future__ import annotations

import json

from conftest import compose_cfg

from analysis import metrics, naming
from analysis.load import load
from surge_bench.run import run


def test_units_labels_and_terms_come_from_summary_json(tmp_path):
    cfg = compose_cfg(["objective=mups_slice", "optimizer=cmaes", "optimizer.popsize=4", "generations=1",
                       "objective.n_steps=5", "objective.threads=1"])
    run(cfg, tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    info = summary["objective_info"]
    assert (info["params"], info["units"], info["labels"]) == (["k_s", "l_0"], ["N/m", "m"], ["$k_s$", "$l_0$"])
    assert info["cost_terms"] == ["heat", "mech", "height", "speed", "fall_penalty"]
    load([tmp_path])
    assert naming.param_label("k_s") == "$k_s$ [N/m]" and naming.param_label("l_0") == "$l_0$ [m]"
    assert metrics.term_order() == ("heat", "height", "mech", "speed", "fall_penalty")

    for key in ("labels", "cost_terms"):  # an old record: units only
        del summary["objective_info"][key]
    (tmp_path / "run" / "summary.json").write_text(json.dumps(summary))
    load([tmp_path])
    assert naming.param_label("k_s") == "k_s [N/m]" and naming.param_label("x3") == "x3"
    assert metrics.term_order() == ("heat", "height", "fall_penalty")
