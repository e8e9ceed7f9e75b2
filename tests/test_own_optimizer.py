"""README "Add your own optimizer", done as written, from a temporary folder: one module on
PYTHONPATH, one YAML found through ``hydra.searchpath``, no edit to the project (the example is
named local_search: random_search is a built-in config now). The run is
recorded with the YAML's display metadata, and ``python -m analysis`` shows the method with its own
label, colour and order in the table, the figures and methods.csv."""
from __future__ import annotations

import json
import os
import textwrap

import pandas as pd
from conftest import ROOT, run_cli

OPTIMIZER_PY = '''
"""(1+λ) local search: resample around the best design so far with a fixed step (an example)."""
import numpy as np

from optimizers.base import Optimizer, record_extras


class LocalSearch(Optimizer):
    def __init__(self, space, rng, popsize=16, sigma0=0.2, name=None):
        super().__init__(space, rng, popsize, name)
        self.sigma = float(sigma0)
        self.best_x, self.best_f = space.x0.copy(), np.inf

    def _prepare(self, objective, generation):
        return record_extras(eta=0.0)

    def _ask(self):
        steps = self.rng.standard_normal((self.popsize, self.space.dim))
        return self.space.clip(self.best_x + self.sigma * steps)

    def _tell(self, X, evaluation):
        i = int(np.argmin(evaluation.fitness))
        if evaluation.fitness[i] < self.best_f:
            self.best_x, self.best_f = X[i].copy(), float(evaluation.fitness[i])

    @property
    def sampling_mean(self):
        return self.best_x

    @property
    def step_size(self):
        return self.sigma
'''

OPTIMIZER_YAML = '''
# My own optimizer: the module is on PYTHONPATH, this file in <my conf>/optimizer/.
_target_: my_optimizers.local_search.LocalSearch
name: local_search
popsize: 16
sigma0: 0.2
display:
  label: My Local Search
  colour: "#3F3F3F"
  order: 5
'''


def test_own_optimizer_from_a_temp_dir_runs_records_and_appears_in_the_analysis(tmp_path):
    pkg = tmp_path / "my_optimizers"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "local_search.py").write_text(textwrap.dedent(OPTIMIZER_PY))
    (tmp_path / "my_conf" / "optimizer").mkdir(parents=True)
    (tmp_path / "my_conf" / "optimizer" / "local_search.yaml").write_text(textwrap.dedent(OPTIMIZER_YAML))
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    search = f"hydra.searchpath=[file://{tmp_path / 'my_conf'}]"
    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "optimizer=local_search,cmaes", "objective=sphere", "generations=6", "seed=0,1", search,
                   f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"], cwd=tmp_path, env=env, in_process=True)
    assert res.returncode == 0, res.stderr
    summaries = [json.loads(p.read_text()) for p in sorted(sweep.rglob("summary.json"))]
    mine = [s for s in summaries if s["optimizer"] == "local_search"]
    assert len(mine) == 2 and all(s["status"] == "complete" for s in summaries)
    assert mine[0]["display"] == {"label": "My Local Search", "colour": "#3F3F3F", "order": 5}
    assert mine[0]["optimizer_target"] == "my_optimizers.local_search.LocalSearch"

    report = tmp_path / "report"
    res = run_cli([str(sweep), "--out", str(report)], cwd=tmp_path, module="analysis", env=env, in_process=True)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = [line for line in (report / "table.md").read_text().splitlines() if line.startswith("| ")]
    assert rows[1].startswith("| My Local Search |") and rows[2].startswith("| CMA-ES |")  # order 5 < 10
    methods = pd.read_csv(report / "methods.csv").set_index("method")
    assert methods.loc["local_search", "label"] == "My Local Search"
    assert methods.loc["local_search", "colour"] == "#3F3F3F" and methods.loc["local_search", "order"] == 5
    assert methods.loc["cmaes", "colour"] != methods.loc["local_search", "colour"]
    figures = (report / "figures.md").read_text()
    assert (report / "bsf_sphere.png").exists() and "My Local Search" in figures
    assert "## Failed" not in figures
    assert not (ROOT / "conf" / "optimizer" / "local_search.yaml").exists()  # no edit to the project
