"""docs/policies.md "Add your own policy", done as written: a new MUPS policy is one file and one YAML, from a temporary folder: a :class:`Policy` subclass in a
module on ``sys.path`` and ``<my conf>/objective/policy/hold.yaml`` found through ``hydra.searchpath``,
chosen with ``objective/policy=hold``; no edit to the project. In process: compose, then ``run``."""
from __future__ import annotations

import json
import textwrap

from conftest import CONF, compose_cfg, recipe_blocks

from surge_bench.run import run

POLICY_PY, POLICY_YAML = recipe_blocks("policies.md", "Add your own policy")  # the how-to's two files


def test_own_policy_from_a_temp_dir_is_one_file_and_one_yaml(tmp_path, monkeypatch):
    pkg = tmp_path / "my_policies"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "hold.py").write_text(textwrap.dedent(POLICY_PY))
    (tmp_path / "my_conf" / "objective" / "policy").mkdir(parents=True)
    (tmp_path / "my_conf" / "objective" / "policy" / "hold.yaml").write_text(textwrap.dedent(POLICY_YAML))
    monkeypatch.syspath_prepend(str(tmp_path))
    search = f"hydra.searchpath=[file://{tmp_path / 'my_conf'}]"
    cfg = compose_cfg([search, "objective=mups_slice", "objective/policy=hold", "objective.policy.knee=-1.3",
                       "optimizer=cmaes", "optimizer.popsize=4", "generations=2", "objective.n_steps=10",
                       "objective.threads=1"])
    assert cfg.objective.policy == {"_target_": "my_policies.hold.Hold.from_task", "_partial_": True, "knee": -1.3}
    summary = run(cfg, tmp_path / "run")
    assert summary["status"] == "complete"
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert written["objective_info"]["policy"] == {"name": "hold"}
    assert (written["objective_info"]["sim_path"], written["objective_info"]["sim_path_reason"]) == (
        "python", "the 'hold' policy has no compiled kernel")  # a new policy runs the Python loop, and says so
    assert not (CONF / "objective" / "policy" / "hold.yaml").exists()  # no edit to the project
