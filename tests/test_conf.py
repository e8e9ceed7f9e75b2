"""Every conf/ entry composes and instantiates (the registry consistency test)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONF, ROOT, compose_cfg
from omegaconf import OmegaConf

from surge_bench.run import build

OPTIMIZERS = sorted(p.stem for p in (CONF / "optimizer").glob("*.yaml"))
OBJECTIVES = sorted(p.stem for p in (CONF / "objective").glob("*.yaml"))
GRADIENT_FREE = {"cmaes"}
VALUE_ONLY = {"bbob"}


def test_the_five_optimizers_are_registered():
    assert {"cmaes", "surge", "surge_nodecay", "gd", "guided_es"} <= set(OPTIMIZERS)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_objective_instantiates_and_evaluates(objective):
    cfg = compose_cfg([f"objective={objective}", "optimizer=cmaes", "generations=2"])
    obj, opt = build(cfg)
    assert obj.name == cfg.objective.name
    X = np.repeat(obj.space.x0[None], 2, axis=0)
    f = obj.evaluate(X)
    assert f.shape == (2,) and np.all(np.isfinite(f))
    assert f[0] == f[1]


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_optimizer_instantiates(optimizer):
    cfg = compose_cfg([f"optimizer={optimizer}", "objective=sphere"])
    _, opt = build(cfg)
    assert opt.name == cfg.optimizer.name == optimizer


def test_surge_nodecay_is_a_configuration_not_a_subclass():
    cfg = compose_cfg(["optimizer=surge_nodecay", "objective=sphere"])
    _, opt = build(cfg)
    _, ref = build(compose_cfg(["optimizer=surge", "objective=sphere"]))
    assert type(opt) is type(ref)
    assert opt.schedule(30, 50, 0.1, 1.0) == pytest.approx(0.1)
    assert ref.schedule(30, 50, 0.1, 1.0) < 0.1


def test_paper_defaults():
    cfg = compose_cfg(["optimizer=surge"])
    assert cfg.generations == 50
    assert (cfg.optimizer.popsize, cfg.optimizer.sigma0, cfg.optimizer.eta0, cfg.optimizer.grad_clip) == (16, 0.2, 0.1, 1.0)
    assert compose_cfg(["optimizer=gd"]).optimizer.lr == 0.01


def test_launcher_is_joblib_with_one_worker_per_core():
    from hydra import compose as hcompose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = hcompose(config_name="config", return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    from surge_bench.resources import cores
    assert cfg.hydra.launcher.n_jobs == cores()  # the allocation (SLURM_CPUS_PER_TASK or affinity)
    assert Path(cfg.hydra.sweep.dir).parts[0] == "outputs"


# ---------------------------------------------------------------- configs that compose

COMPOSED = ROOT / "tests" / "data" / "composed_objectives.yaml"


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_composed_objective_config_is_unchanged_by_the_defaults_lists(objective):
    """mups_slice inherits from mups and the synthetic landscapes from one base, yet each composes
    to exactly the node it had when every file was written out in full (order of keys aside:
    with a shared base, a landscape's own parameters now follow ``surrogate``)."""
    expected = yaml.safe_load(COMPOSED.read_text())
    for entry in ("config", "landscape", "gradquality", "render"):
        node = OmegaConf.to_container(compose_cfg([f"objective={objective}"], config_name=entry).objective)
        assert node == expected[objective], entry


def test_mups_slice_and_the_synthetic_landscapes_inherit():
    slice_yaml = yaml.safe_load((CONF / "objective" / "mups_slice.yaml").read_text())
    assert slice_yaml["defaults"] == ["mups", "_self_"]
    assert set(slice_yaml) == {"defaults", "name", "active", "x0_physical"}
    mups, part = (OmegaConf.to_container(compose_cfg([f"objective={o}"]).objective) for o in ("mups", "mups_slice"))
    assert {k for k in mups if mups[k] != part[k]} == {"name", "active", "x0_physical"}
    for name in ("sphere", "ellipsoid", "rosenbrock", "rastrigin", "flat_basin"):
        own = yaml.safe_load((CONF / "objective" / f"{name}.yaml").read_text())
        assert own["defaults"][0] == "/objective_base/synthetic@_here_"
        assert not {"_target_", "dim", "lower", "upper", "surrogate"} & set(own)  # written once, in the base


def test_no_entry_repeats_hydra_job_chdir():
    """chdir is Hydra 1.3's default (False) for every entry; no config repeats it."""
    for path in CONF.rglob("*.yaml"):
        assert "chdir" not in path.read_text(), path
