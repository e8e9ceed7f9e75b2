"""The 24 BBOB functions (objectives/bbob.py) equal COCO's (``cocoex``, suite ``bbob``): the same
x_opt and f_opt, and f - f_opt to 1e-8 relative at uniform points of [-5, 5]^n and at points within
±0.01 of x_opt (where pycma's batch f7 was flat and COCO's is not), for several instances and
dimensions."""
from __future__ import annotations

import cocoex
import numpy as np
import pytest

from objectives.bbob import FUNCTIONS, BbobObjective

DIMS, INSTANCES = (2, 5, 10), (1, 2, 15, 80)
SUITE = cocoex.Suite("bbob", "instances: 1-100", "dimensions: 2,5,10")


def coco_x_opt(problem, folder) -> np.ndarray:
    """COCO's x_opt of a problem: cocoex writes it (with no other way to read it) into the working folder."""
    problem._best_parameter("print")
    path = folder / "._bbob_problem_best_parameter.txt"
    x_opt = np.atleast_1d(np.loadtxt(path))
    path.unlink()
    return x_opt


@pytest.mark.parametrize("function", FUNCTIONS)
def test_bbob_equals_cocoex(function, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(function)
    for dim in DIMS:
        for instance in INSTANCES:
            problem = SUITE.get_problem_by_function_dimension_instance(function, dim, instance)
            ours = BbobObjective(function=function, instance=instance, dim=dim)
            x_opt = coco_x_opt(problem, tmp_path)
            np.testing.assert_allclose(ours.x_opt, x_opt, rtol=0, atol=1e-9)  # f20: COCO prints x_opt to 1e-10
            f_opt = problem(x_opt)
            assert ours.fopt_raw == pytest.approx(f_opt, rel=1e-12, abs=1e-12)
            X = np.concatenate([rng.uniform(-5, 5, (40, dim)),
                                np.clip(x_opt + rng.uniform(-0.01, 0.01, (120, dim)), -5, 5)])
            coco = np.array([problem(x) for x in X]) - f_opt
            assert np.all(coco >= 0)
            # relative; the 1e-12 absolute part covers f5's flat region beyond its x_opt (f - f_opt = 0)
            np.testing.assert_allclose(ours.evaluate(X), coco, rtol=1e-8, atol=1e-12,
                                       err_msg=f"f{function} instance {instance} {dim}-D")
            problem.free()
