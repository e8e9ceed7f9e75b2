"""Sweep -> analysis, end to end: a tiny synthetic_bias-style sweep from the preset, then the report."""
from __future__ import annotations

import pandas as pd
from conftest import run_cli


def test_tiny_synthetic_bias_sweep_then_analysis(tmp_path):
    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "+experiment=synthetic_bias", "optimizer=cmaes,surge", "objective=sphere",
                   "objective.surrogate.angle_deg=0,90", "seed=0,1", "generations=3", f"hydra.sweep.dir={sweep}",
                   "hydra.launcher.n_jobs=2"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    assert len(list(sweep.glob("*/summary.json"))) == 8
    report = tmp_path / "report"
    res = run_cli([str(sweep), "--out", str(report), "--bootstrap", "200"], cwd=tmp_path, module="analysis", in_process=True)
    assert res.returncode == 0, res.stderr
    table = (report / "table.md").read_text()
    assert "CMA-ES" in table and "SurGE" in table and "surrogate.angle_deg=90" in table
    assert (report / "table.tex").stat().st_size > 0
    for name in ("bias_surrogate.angle_deg.png", "figures.md", "runs.md"):
        assert (report / name).stat().st_size > 0, name
    assert any(report.glob("bsf_sphere*.png"))
    runs = pd.read_csv(report / "runs.csv")
    assert len(runs) == 8 and set(runs.status) == {"complete"}
