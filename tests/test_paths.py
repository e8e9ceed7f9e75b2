"""summary.json's objective_info names the simulator loop and the surrogate pass a MUPS run uses
(``sim_path`` compiled | python, ``surrogate_path`` adjoint | torch, each with the reason of a fallback),
and the run logs them once (docs/records.md)."""
from __future__ import annotations

import json
import logging

import pytest
from conftest import compose_cfg
from hydra.utils import instantiate

from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import FunctionPolicy
from surge_bench.run import run


def _paths(overrides):
    return instantiate(compose_cfg([*overrides, "objective.threads=1"]).objective).paths()


@pytest.mark.parametrize("overrides, expected", [
    ([], ("compiled", None, "adjoint", None)),
    (["objective=mups_leg"], ("compiled", None, "torch", "the SRB depends on the design (mups_leg)")),
    (["objective.surrogate.compiled=false"], ("compiled", None, "torch", "objective.surrogate.compiled is false")),
    (["objective.surrogate.detail=true"], ("compiled", None, "torch", "objective.surrogate.detail is true")),
    (["objective.sim.compiled=false"], ("python", "objective.sim.compiled is false", "adjoint", None)),
    (["objective/policy=reference"], ("compiled", None, "torch", "the 'reference' policy has no compiled adjoint")),
])
def test_paths_of_the_configured_problem(overrides, expected):
    p = _paths(overrides)
    assert (p["sim_path"], p["sim_path_reason"], p["surrogate_path"], p["surrogate_path_reason"]) == expected


def test_a_python_loop_policy_says_so():
    obj = MupsObjective(policy=lambda task: FunctionPolicy(lambda obs, d: obs.q * 0.0, name="zero", traceable=False),
                        threads=1, n_steps=5)
    assert obj.paths() == {"sim_path": "python", "sim_path_reason": "the 'zero' policy has no compiled kernel",
                           "surrogate_path": "torch", "surrogate_path_reason": "the 'zero' policy has no compiled adjoint"}


def test_the_run_records_and_logs_the_paths_once(tmp_path, caplog):
    cfg = compose_cfg(["objective=mups_leg", "optimizer=cmaes", "optimizer.popsize=4", "generations=1",
                       "objective.n_steps=5", "objective.threads=1"])
    with caplog.at_level(logging.INFO, logger="surge_bench"):
        run(cfg, tmp_path / "run")
    info = json.loads((tmp_path / "run" / "summary.json").read_text())["objective_info"]
    assert (info["sim_path"], info["surrogate_path"]) == ("compiled", "torch")
    assert info["surrogate_path_reason"] == "the SRB depends on the design (mups_leg)"
    said = [r.getMessage() for r in caplog.records if r.getMessage().startswith("paths:")]
    assert said == ["paths: sim compiled; surrogate torch (the SRB depends on the design (mups_leg))"]


def test_an_objective_without_a_surrogate_says_none():
    info = instantiate(compose_cfg(["objective=bbob"]).objective).describe()
    assert info["surrogate_path"] == "none" and "sim_path" not in info
