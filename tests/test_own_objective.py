"""docs/objectives.md "Add your own objective", done as written, from a temporary folder: one module on
``sys.path`` and one YAML found through ``hydra.searchpath``, no edit to the project; composed and run in
process like tests/test_own_policy.py, and an objective that forgets the harness's ``rng`` gets one line
saying so."""
from __future__ import annotations

import json
import sys
import textwrap

import pytest
from conftest import CONF, compose_cfg, recipe_blocks

from objectives.space import ConfigError
from surge_bench.run import build, run

OBJECTIVE_PY, OBJECTIVE_YAML = recipe_blocks("objectives.md", "Add your own objective")  # the how-to's two files


def _install(tmp_path, monkeypatch, source: str) -> str:
    pkg = tmp_path / "my_objectives"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "styblinski_tang.py").write_text(textwrap.dedent(source))
    (tmp_path / "my_conf" / "objective").mkdir(parents=True, exist_ok=True)
    (tmp_path / "my_conf" / "objective" / "styblinski_tang.yaml").write_text(textwrap.dedent(OBJECTIVE_YAML))
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ("my_objectives", "my_objectives.styblinski_tang"):  # this test's own copy, not an earlier test's
        monkeypatch.delitem(sys.modules, name, raising=False)
    return f"hydra.searchpath=[file://{tmp_path / 'my_conf'}]"


def test_own_objective_from_a_temp_dir_is_one_file_and_one_yaml(tmp_path, monkeypatch):
    search = _install(tmp_path, monkeypatch, OBJECTIVE_PY)
    cfg = compose_cfg([search, "optimizer=cmaes", "objective=styblinski_tang", "objective.dim=3", "generations=3"])
    summary = run(cfg, tmp_path / "run")
    assert summary["status"] == "complete"
    info = json.loads((tmp_path / "run" / "summary.json").read_text())["objective_info"]
    assert info["name"] == "styblinski_tang" and info["params"] == ["x0", "x1", "x2"]
    assert summary["final_bsf"] <= summary["f_x0"]
    assert not (CONF / "objective" / "styblinski_tang.yaml").exists()  # no edit to the project


def test_an_objective_without_rng_is_told_the_harness_passes_it(tmp_path, monkeypatch):
    search = _install(tmp_path, monkeypatch, OBJECTIVE_PY.replace("def __init__(self, dim=2, rng=None):",
                                                                  "def __init__(self, dim=2):"))
    cfg = compose_cfg([search, "optimizer=cmaes", "objective=styblinski_tang"])
    with pytest.raises(ConfigError) as err:
        build(cfg)
    assert str(err.value) == ("objective: StyblinskiTang takes no 'rng', which the harness passes to every objective "
                              "(not a config key): give its constructor a parameter rng=None")
