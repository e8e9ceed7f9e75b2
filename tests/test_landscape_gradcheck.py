"""Landscape entry and gradient-quality tool on synthetic 2-D objectives (no simulator needed)."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import CONF, run_cli

from objectives.synthetic_objective import SyntheticObjective
from surge_bench.gradcheck import gradient_check


def test_landscape_cli_on_a_2d_synthetic_objective(tmp_path):
    out = tmp_path / "ls"
    res = run_cli(["objective=rosenbrock", "objective.dim=2", "grid=9", f"hydra.run.dir={out}"], cwd=tmp_path,
                  module="surge_bench.landscape", in_process=True)
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "landscape.csv")
    assert len(frame) == 81
    assert {"ix", "iy", "x0", "x1", "x_x0", "x_x1", "objective", "flagged", "grad_ad_x0", "grad_ad_x1",
            "grad_fd_x0", "grad_fd_x1"} <= set(frame.columns)
    # xy indexing: the first parameter varies along ix
    row = frame[(frame.ix == 8) & (frame.iy == 0)].iloc[0]
    assert row.x0 == pytest.approx(2.0) and row.x1 == pytest.approx(-2.0)
    # exact surrogate: the AD field equals the FD field up to the FD error
    ad = frame[["grad_ad_x0", "grad_ad_x1"]].to_numpy()
    fd = frame[["grad_fd_x0", "grad_fd_x1"]].to_numpy()
    with np.errstate(invalid="ignore"):  # the optimum itself has a zero gradient
        cos = (ad * fd).sum(1) / (np.linalg.norm(ad, axis=1) * np.linalg.norm(fd, axis=1))
    assert np.nanmedian(cos) > 0.999
    assert json.loads((out / "summary.json").read_text())["kind"] == "landscape"


def test_landscape_rejects_a_4d_objective(tmp_path):
    res = run_cli(["objective=sphere", "grid=5", f"hydra.run.dir={tmp_path / 'x'}"], cwd=tmp_path,
                  module="surge_bench.landscape", in_process=True)
    assert res.returncode == 2 and "needs a 2-D objective" in res.stderr


@pytest.mark.parametrize("angle", [0.0, 45.0, 90.0])
def test_gradient_check_measures_the_rotation_angle(angle):
    kind = {"kind": "rotated", "angle_deg": angle} if angle else {"kind": "exact"}
    obj = SyntheticObjective(name="s", landscape="ellipsoid", dim=4, lower=-2, upper=2, x0=0.0, condition=10.0,
                             surrogate=kind, rng=np.random.default_rng(0))
    rows = gradient_check(obj, np.array([[0.3, -0.5, 1.2, 0.1], [-1.0, 0.4, 0.2, 1.5]]), step=1e-4)
    for row in rows:
        assert row["cos"] == pytest.approx(np.cos(np.radians(angle)), abs=1e-6)
        assert row["norm_ratio"] == pytest.approx(1.0, rel=1e-6)


def test_gradient_check_is_recorded_per_generation(tmp_path):
    out = tmp_path / "r"
    res = run_cli(["optimizer=surge", "objective=sphere", "objective.surrogate.kind=rotated",
                   "objective.surrogate.angle_deg=60", "generations=3", "record.gradient_check=true",
                   f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    gens = pd.read_csv(out / "generations.csv")
    np.testing.assert_allclose(gens.gc_cos, 0.5, atol=1e-3)
    assert list(gens.columns[-4:]) == ["time_s", "time_grad_s", "time_eval_s", "time_update_s"]


@pytest.mark.parametrize("preset", sorted(p.stem for p in (CONF / "experiment").glob("*.yaml")))
def test_experiment_presets_compose(preset):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+experiment={preset}"], return_hydra_config=True)
    assert cfg.hydra.sweeper.params, "each preset carries its own sweep"
    assert "experiments" in cfg.hydra.sweep.dir
