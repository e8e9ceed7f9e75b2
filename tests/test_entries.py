"""Every command-line entry: a console script in pyproject, a correct --help, and (the survey)
composing conf/ like the other Hydra entries."""
from __future__ import annotations

import importlib

import pytest
import tomllib
from conftest import ROOT, compose_cfg, run_cli

SCRIPTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
# console script -> the `python -m` module it stands for
ENTRIES = {
    "surge-bench": "surge_bench",
    "surge-bench-landscape": "surge_bench.landscape",
    "surge-bench-gradquality": "surge_bench.gradquality",
    "surge-bench-render": "mups_tools.render",
    "surge-bench-bench": "mups_tools.bench",
    "surge-bench-survey": "mups_tools.survey",
    "surge-bench-analysis": "analysis",
    "surge-bench-analysis-bench": "analysis.bench",
    "surge-bench-train-policy": "mups_tools.train_policy",
    "surge-bench-policy-report": "mups_tools.policy_report",
    "surge-bench-study": "mups_tools.study",
}


def test_every_entry_has_a_console_script_that_resolves():
    assert set(SCRIPTS) == set(ENTRIES)
    for script, target in SCRIPTS.items():
        module, attr = target.split(":")
        assert module.split(".__main__")[0] == ENTRIES[script]
        assert callable(getattr(importlib.import_module(module), attr)), script


@pytest.mark.parametrize("script", sorted(ENTRIES))
def test_every_entry_has_a_correct_help(tmp_path, script):
    res = run_cli(["--help"], cwd=tmp_path, module=ENTRIES[script])
    assert res.returncode == 0, res.stderr
    text = res.stdout
    if script == "surge-bench-analysis":  # argparse
        assert text.startswith("usage: python -m analysis") and "--baseline" in text and "display" in text
    elif script == "surge-bench-analysis-bench":  # argparse
        assert text.startswith("usage: python -m analysis.bench") and "--runs" in text and "--keep" in text
    elif script == "surge-bench-study":  # subcommands, each argparse
        assert text.startswith("usage: surge-bench-study {checkpoints,policies,apex-budget,frontier}")
    else:  # Hydra: our header naming the script and its module, then the groups and the config
        first = text.splitlines()[0]
        assert first.startswith(f"{script} (python -m {ENTRIES[script]})"), first
        assert "Usage:" in text and "== Configuration groups ==" in text and "== Config ==" in text
        assert "is powered by Hydra" not in text  # Hydra's generic header is replaced
    assert list(tmp_path.iterdir()) == []  # --help writes nothing


def test_survey_composes_conf_and_writes_its_report(tmp_path):
    cfg = compose_cfg(["slice.fixed=centre"], config_name="survey")
    assert cfg.slice.name == "mups_slice" and cfg.full.name == "mups" and cfg.slice.fixed == "centre"
    out = tmp_path / "survey"
    res = run_cli(["grid=2", "random=2", "timing=false", "slice.n_steps=10", "full.n_steps=10",
                   f"hydra.run.dir={out}"], cwd=tmp_path, module="mups_tools.survey")
    assert res.returncode == 0, res.stderr
    report = (out / "survey.md").read_text()
    assert report in res.stdout
    assert "2x2 (k_s, l_0) slice grid of mups_slice, l_r = 0.1, l_c = 0.02" in report
    assert "2 uniform random 4-D designs of mups (seed 0)" in report and "hop all 10 steps" in report
    res = run_cli(["objective@slice=mups", "grid=2", "random=2", "timing=false", f"hydra.run.dir={tmp_path / 'bad'}"],
                  cwd=tmp_path, module="mups_tools.survey")
    assert res.returncode == 2 and "config error: slice: the survey grids a 2-D objective" in res.stderr
