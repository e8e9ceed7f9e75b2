"""Synthetic landscapes, surrogate-bias models, the BBOB wrapper and their Hydra configs."""
from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import compose_cfg
from hydra.utils import instantiate

from objectives.base import NoSurrogateError
from objectives.bbob import BbobObjective
from objectives.space import ConfigError
from objectives.surrogate_bias import build_surrogate
from objectives.synthetic import LANDSCAPES
from objectives.synthetic_objective import SyntheticObjective

CONFIGS = ["sphere", "ellipsoid", "rosenbrock", "rastrigin", "flat_basin", "bbob"]


def make(landscape="sphere", dim=2, surrogate=None, rng=None, **params):
    return SyntheticObjective(name=landscape, landscape=landscape, dim=dim, lower=-2.0, upper=2.0, x0=0.0,
                              surrogate=surrogate, rng=rng, **params)


def central_difference(f, x, h=1e-6):
    E = np.eye(x.size) * h
    return np.array([(f(x + e) - f(x - e)) / (2 * h) for e in E])


def angle_deg(a, b):
    return math.degrees(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))


@pytest.mark.parametrize("landscape", sorted(LANDSCAPES))
@pytest.mark.parametrize("dim", [2, 5])
def test_optimum_has_f_star(landscape, dim):
    obj = make(landscape, dim)
    center = np.linspace(-1.0, 1.5, dim)
    moved = make(landscape, dim, center=center.tolist())
    assert obj.evaluate(obj.x_opt[None])[0] == pytest.approx(obj.f_opt, abs=1e-12)
    assert moved.evaluate(center[None])[0] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(moved.true_grad(center), 0.0, atol=1e-12)
    assert not np.allclose(obj.x_opt, obj.space.x0), "the default optimum must be away from x0"
    assert np.all((obj.x_opt > obj.space.lower) & (obj.x_opt < obj.space.upper))


@pytest.mark.parametrize("landscape", sorted(LANDSCAPES))
@pytest.mark.parametrize("dim", [2, 5])
def test_gradient_matches_central_differences(landscape, dim):
    obj = make(landscape, dim)
    rng = np.random.default_rng(dim)
    near_optimum = obj.x_opt + 0.3 * rng.standard_normal((3, dim))  # where the flat basin has slope
    points = np.vstack([rng.uniform(-2.0, 2.0, (3, dim)), near_optimum])
    for x in points:
        fd = central_difference(lambda y: obj.evaluate(y[None])[0], x)
        g = obj.true_grad(x)
        assert np.allclose(g, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.linalg.norm(g))), (x, g, fd)


def test_flat_basin_plateau_has_almost_no_gradient():
    obj = make("flat_basin", 4)
    x0 = obj.space.x0
    assert np.linalg.norm(obj.true_grad(x0)) < 1e-2
    assert obj.evaluate(x0[None])[0] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("dim", [2, 3, 5])
@pytest.mark.parametrize("angle", [10.0, 30.0, 90.0, 150.0])
def test_rotated_gradient_has_the_angle_and_the_norm(dim, angle):
    obj = make("ellipsoid", dim, surrogate={"kind": "rotated", "angle_deg": angle}, condition=10.0)
    for x in np.random.default_rng(7).uniform(-2.0, 2.0, (5, dim)):
        r = obj.surrogate_detailed(x)
        g = r.info["true_grad"]
        assert np.linalg.norm(r.grad) == pytest.approx(np.linalg.norm(g), rel=1e-12)
        assert angle_deg(r.grad, g) == pytest.approx(angle, abs=1e-6)
        assert r.info["cosine"] == pytest.approx(math.cos(math.radians(angle)), abs=1e-9)


def test_rotation_is_counter_clockwise_in_2d_and_fixed_across_points():
    bias = build_surrogate({"kind": "rotated", "angle_deg": 90.0}, dim=2)
    turned = bias.wrap(lambda x: np.asarray(x, dtype=float))
    assert np.allclose(turned(np.array([1.0, 0.0])), [0.0, 1.0])
    assert np.allclose(turned(np.array([0.0, 2.0])), [-2.0, 0.0])


def test_rotated_gradient_along_the_unpaired_axis_still_turns():
    bias = build_surrogate({"kind": "rotated", "angle_deg": 40.0}, dim=3)
    g = np.array([0.0, 0.0, 3.0])
    out = bias.wrap(lambda x: g)(np.zeros(3))
    assert angle_deg(out, g) == pytest.approx(40.0) and np.linalg.norm(out) == pytest.approx(3.0)


def test_noisy_gradient_is_reproducible_and_has_the_relative_size():
    cfg = {"kind": "noisy", "relative_noise": 0.5}
    a, b = (make("sphere", 5, surrogate=cfg, rng=np.random.default_rng(3)) for _ in range(2))
    x = np.full(5, -0.5)
    ga = np.array([a.surrogate(x)[1] for _ in range(4000)])
    gb = np.array([b.surrogate(x)[1] for _ in range(4000)])
    assert np.array_equal(ga, gb)
    g = a.true_grad(x)
    assert not np.allclose(ga[0], ga[1])
    assert np.mean(np.linalg.norm(ga - g, axis=1)) / np.linalg.norm(g) == pytest.approx(0.5, rel=0.03)
    assert np.allclose(ga.mean(axis=0), g, atol=0.05 * np.linalg.norm(g)), "noise must be unbiased"


def test_noisy_needs_a_generator():
    with pytest.raises(ConfigError, match="objective.surrogate.kind=noisy needs rng"):
        make("sphere", 2, surrogate={"kind": "noisy", "relative_noise": 0.1})


@pytest.mark.parametrize("landscape", sorted(LANDSCAPES))
def test_shifted_gradient_vanishes_at_the_shifted_optimum(landscape):
    shift = [0.3, -0.2, 0.1]
    obj = make(landscape, 3, surrogate={"kind": "shifted", "shift": shift})
    at = obj.x_opt + np.array(shift)
    r = obj.surrogate_detailed(at)
    assert np.allclose(r.grad, 0.0, atol=1e-12)
    assert r.value == pytest.approx(obj.evaluate(at[None])[0])
    assert np.linalg.norm(r.info["true_grad"]) > 1e-3
    assert np.allclose(obj.surrogate(obj.x_opt)[1], obj.true_grad(obj.x_opt - np.array(shift)))


def test_kinds_compose_innermost_first():
    obj = make("sphere", 2, surrogate={"kind": ["shifted", "rotated"], "shift": 0.5, "angle_deg": 90.0})
    x = np.array([0.0, 0.0])
    shifted = obj.true_grad(x - 0.5)
    assert np.allclose(obj.surrogate(x)[1], [-shifted[1], shifted[0]])


@pytest.mark.parametrize("landscape", sorted(LANDSCAPES))
def test_batch_equals_rows_and_exact_surrogate_is_the_true_gradient(landscape):
    obj = make(landscape, 4)
    X = np.random.default_rng(11).uniform(-2.0, 2.0, (6, 4))
    ev = obj.evaluate_detailed(X)
    assert ev.fitness.shape == (6,) and not ev.flagged.any()
    assert np.allclose(ev.fitness, [obj.evaluate(x[None])[0] for x in X], rtol=0, atol=0)
    value, grad = obj.surrogate(X[0])
    assert value == ev.fitness[0] and np.array_equal(grad, obj.true_grad(X[0]))


def test_evaluate_never_raises_on_non_finite_candidates():
    obj = make("rosenbrock", 3)
    ev = obj.evaluate_detailed(np.array([[np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0], [1e200, 1.0, 1.0], [0.0, 0.0, 0.0]]))
    assert ev.flagged.tolist() == [True, True, True, False]
    assert np.all(np.isfinite(ev.fitness)) and np.all(ev.fitness[:3] == obj.penalty)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"landscape": "banana"}, "objective.landscape"),
        ({"surrogate": {"kind": "wiggly"}}, "objective.surrogate.kind"),
        ({"surrogate": {"kind": "exact", "angle": 3}}, "objective.surrogate.angle"),
        ({"surrogate": {"kind": "exact", "angle_deg": 30.0}}, "objective.surrogate.angle_deg"),
        ({"surrogate": {"kind": "shifted", "shift": [1.0, 2.0, 3.0]}}, "objective.surrogate.shift"),
        ({"surrogate": {"kind": "noisy", "relative_noise": -1.0}}, "objective.surrogate.relative_noise"),
        ({"condition": 10.0}, "objective.condition"),
        ({"center": [1.0, 2.0, 3.0]}, "objective.center"),
        ({"dim": 0}, "objective.dim"),
        ({"landscape": "rosenbrock", "dim": 1}, "objective.dim"),
        ({"surrogate": {"kind": "rotated", "angle_deg": 5.0}, "dim": 1}, "objective.surrogate.kind"),
    ],
)
def test_bad_settings_name_the_field(kwargs, field):
    args = {"landscape": "sphere", "dim": 2, "rng": np.random.default_rng(0), **kwargs}
    landscape, dim = args.pop("landscape"), args.pop("dim")
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")) as err:
        make(landscape, dim, **args)
    if field == "objective.landscape":
        assert all(name in str(err.value) for name in LANDSCAPES)
    if field == "objective.surrogate.kind":
        assert "dim" in str(err.value) or all(k in str(err.value) for k in ("exact", "rotated", "noisy", "shifted"))


def test_bounds_errors_come_from_the_design_space():
    with pytest.raises(ConfigError, match="objective.bounds"):
        SyntheticObjective("s", "sphere", 2, lower=1.0, upper=1.0, x0=1.0, surrogate=None)


@pytest.mark.parametrize("function", range(1, 25))
def test_bbob_is_zero_at_its_optimum_and_nonnegative_elsewhere(function):
    obj = BbobObjective(function=function, instance=2, dim=5)
    assert obj.evaluate(obj.x_opt[None])[0] == pytest.approx(0.0, abs=1e-8)
    X = np.random.default_rng(function).uniform(-5.0, 5.0, (20, 5))
    assert np.all(obj.evaluate(X) >= -1e-8)


def test_bbob_is_deterministic_and_leaves_the_global_rng_alone():
    np.random.seed(1234)
    before = np.random.get_state()
    X = np.random.default_rng(0).uniform(-5.0, 5.0, (8, 3))
    for function in range(1, 25):
        a = BbobObjective(function=function, instance=3, dim=3)
        b = BbobObjective(function=function, instance=3, dim=3)
        assert np.array_equal(a.evaluate(X), b.evaluate(X))
        assert np.array_equal(a.x_opt, b.x_opt)
    after = np.random.get_state()
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]
    assert not np.array_equal(BbobObjective(function=3, instance=1, dim=3).evaluate(X),
                              BbobObjective(function=3, instance=2, dim=3).evaluate(X))


def test_bbob_has_no_surrogate_and_validates_its_settings():
    obj = BbobObjective(name="bbob", function=7, instance=1, dim=2)
    with pytest.raises(NoSurrogateError, match="'bbob'.*f7"):
        obj.surrogate(np.zeros(2))
    assert not obj.has_surrogate
    ev = obj.evaluate_detailed(np.array([[np.nan, 0.0], [0.0, 0.0]]))
    assert ev.flagged.tolist() == [True, False] and np.all(np.isfinite(ev.fitness))
    for kwargs, field in [({"function": 0}, "function"), ({"function": 25}, "function"),
                          ({"function": 2.5}, "function"), ({"instance": 0}, "instance"), ({"dim": 1}, "dim")]:
        with pytest.raises(ConfigError, match=f"objective.{field}"):
            BbobObjective(**{"function": 1, "instance": 1, "dim": 2, **kwargs})


@pytest.mark.parametrize("stem", CONFIGS)
def test_every_config_instantiates_and_evaluates(stem):
    cfg = compose_cfg([f"objective={stem}"]).objective  # composed (defaults lists), as a run sees it
    obj = instantiate(cfg, rng=np.random.default_rng(0))
    assert obj.name == stem and obj.space.dim == 4
    X = obj.space.x0 + 0.2 * np.random.default_rng(1).standard_normal((6, 4))
    ev = obj.evaluate_detailed(X)
    assert ev.fitness.shape == (6,) and np.all(np.isfinite(ev.fitness)) and not ev.flagged.any()
    assert obj.evaluate(obj.x_opt[None])[0] == pytest.approx(0.0, abs=1e-8)
    if obj.has_surrogate:
        assert obj.surrogate(obj.space.x0)[1].shape == (4,)


def test_command_line_style_overrides_select_a_biased_surrogate():
    cfg = compose_cfg(["objective=sphere", "objective.surrogate.kind=rotated",
                       "objective.surrogate.angle_deg=30"]).objective
    obj = instantiate(cfg, rng=np.random.default_rng(0))
    r = obj.surrogate_detailed(obj.space.x0)
    assert angle_deg(r.grad, r.info["true_grad"]) == pytest.approx(30.0)
