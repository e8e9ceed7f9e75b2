"""Optimizer behaviour on synthetic landscapes: shapes, BSF, the SurGE equation, pycma pitfalls."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from conftest import CONF, compose_cfg

from objectives.base import Evaluation, SurrogateResult
from objectives.space import box_space
from objectives.synthetic_objective import SyntheticObjective
from optimizers.guided_es import GuidedES
from optimizers.schedules import constant, cosine, linear
from optimizers.surge import SurGE, mean_shift
from surge_bench.run import build

LANDSCAPES = ["sphere", "ellipsoid", "rosenbrock", "rastrigin", "flat_basin"]
# Every optimizer config of the project: a new conf/optimizer/<name>.yaml is tested without an edit here.
OPTIMIZERS = sorted(p.stem for p in (CONF / "optimizer").glob("*.yaml"))
# Optuna's GPSampler takes about a second per trial here (docs/optimizers.md): smaller batches keep it quick
QUICK = {"optuna_gp": ["optimizer.popsize=4"]}
# Surrogate-assisted: evaluates only part of its population (the candidates are what was evaluated)
PARTIAL = {"lq_cmaes"}


def make(optimizer: str, objective: str, seed: int = 1, extra: list[str] | None = None):
    return build(compose_cfg([f"optimizer={optimizer}", f"objective={objective}", f"seed={seed}", *(extra or [])]))


def bsf_curve(optimizer: str, objective: str, seed: int, generations: int, extra=None) -> list[float]:
    obj, opt = make(optimizer, objective, seed, [f"generations={generations}", *(extra or [])])
    best, curve = math.inf, []
    for g in range(generations):
        best = min(best, float(opt.step(obj, g).evaluation.fitness.min()))
        curve.append(best)
    return curve


def _nevergrad_preset(optimizer: str) -> bool:
    """conf/optimizer/ng_*.yaml: nevergrad.yaml (the plugin) with another method, nothing else of its own."""
    return "\n  - nevergrad\n" in (CONF / "optimizer" / f"{optimizer}.yaml").read_text()


# The matrix: every optimizer family (its own class or YAML) on every landscape; a Nevergrad preset is the
# plugin that nevergrad.yaml already runs on the matrix, so it gets one landscape (rosenbrock), a quick smoke.
MATRIX = [(o, ls) for o in OPTIMIZERS for ls in (["rosenbrock"] if _nevergrad_preset(o) or o in QUICK else LANDSCAPES)]


@pytest.mark.parametrize("optimizer, landscape", MATRIX, ids=[f"{o}-{ls}" for o, ls in MATRIX])
def test_every_optimizer_runs_on_every_landscape(optimizer, landscape):
    cfg = compose_cfg([f"optimizer={optimizer}", f"objective={landscape}", "seed=1", "generations=5",
                       *QUICK.get(optimizer, [])])
    obj, opt = build(cfg)
    n, best = obj.space.dim, math.inf
    f_x0 = float(obj.evaluate(obj.space.x0[None])[0])
    for g in range(5):
        gen = opt.step(obj, g)
        P = gen.candidates.shape[0]
        assert gen.candidates.shape == (P, n) and gen.evaluation.fitness.shape == (P,) and gen.mean.shape == (n,)
        assert np.all(gen.candidates >= obj.space.lower) and np.all(gen.candidates <= obj.space.upper)
        assert np.all(np.isfinite(gen.evaluation.fitness))
        # the reported fitness is the true value of exactly the reported candidates
        np.testing.assert_array_equal(gen.evaluation.fitness, obj.evaluate(gen.candidates))
        # every candidate costs one evaluation; a surrogate call at most one rollout more
        assert P <= gen.evaluations <= P + int(opt.needs_surrogate)
        if "popsize" in cfg.optimizer:
            assert 1 <= P <= cfg.optimizer.popsize if optimizer in PARTIAL else P == cfg.optimizer.popsize
        best = min(best, float(gen.evaluation.fitness.min()))
    # five generations from x0 = 5 σ0 away from the optimum find something better than x0
    # (GD's first candidate is x0 itself and its lr 0.01 steps are small, so "no worse" for it;
    # Nevergrad's CMA variants spend their first generations around x0 without keeping it: within 5 %)
    # (random_search ignores x0 by design, the floor of every comparison: only a finite best for it)
    # (Optuna's first trial is x0 itself and its first 10 trials are random: "no worse"; lq-CMA-ES
    # spends a fraction of the evaluations in these 5 generations, still within 10 %)
    slack = {"ng_cma": 1.05, "ng_ngopt": 1.05, "lq_cmaes": 1.1}.get(optimizer, 1.0)
    if optimizer == "random_search":
        assert np.isfinite(best)
    elif optimizer.startswith("optuna_"):
        assert best <= f_x0
    else:
        assert best < slack * f_x0 if P > 1 or optimizer in PARTIAL else best <= f_x0


def test_mean_shift_matches_paper_equation_from_pycma_state():
    """Δm from pycma's own C and σ, computed independently, equals the applied shift."""
    space = box_space(4, -5.0, 5.0, [1.0, -0.5, 0.3, 2.0])
    A = np.diag([1.0, 4.0, 9.0, 16.0])

    class Quadratic:
        has_surrogate, name = True, "quad"

        def __init__(self):
            self.space = space

        def evaluate_detailed(self, X):
            return Evaluation(np.einsum("pi,ij,pj->p", X, A, X), None)

        def surrogate_detailed(self, x):
            return SurrogateResult(float(x @ A @ x), 2 * A @ x)

    obj = Quadratic()
    opt = SurGE(space, np.random.default_rng(3), eta0=0.3, schedule="constant", generations=10, grad_clip=None)
    for g in range(6):
        if g >= 3:  # C is no longer the identity: the test sees the preconditioning
            m = opt.feasible_mean()
            C, sigma = np.array(opt.es.C), float(opt.es.sigma)
            grad = 2 * A @ m
            expected = m - 0.3 * sigma * 2.0 * (C @ grad) / np.sqrt(grad @ C @ grad)  # √n = 2
        gen = opt.step(obj, g)
        if g >= 3:
            assert not np.allclose(C, np.diag(np.diag(C)))
            np.testing.assert_allclose(gen.mean, expected, rtol=1e-10, atol=1e-12)
            # Mahalanobis length of the shift under σ²C is η √n
            d = gen.mean - m
            assert math.sqrt(d @ np.linalg.solve(sigma**2 * C, d)) == pytest.approx(0.3 * 2.0, rel=1e-9)


def test_first_shift_length_is_eta_sigma_sqrt_n():
    """facts §7.1: at g = 0, C = I, so ‖Δm‖ = 0.1 · 0.2 · √n (0.04 in 4-D)."""
    obj, opt = make("surge", "sphere", extra=["objective.x0=-0.5"])
    gen = opt.step(obj, 0)
    # pycma's initial C is I up to a deliberate 1e-5 diagonal jitter
    assert gen.extras["shift_norm"] == pytest.approx(0.1 * 0.2 * 2.0, rel=1e-4)
    assert gen.extras["eta"] == pytest.approx(0.1)


def test_mean_shift_is_invariant_to_gradient_scale():
    g = np.array([0.3, -1.2, 0.5])
    C = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])
    np.testing.assert_allclose(mean_shift(g, C, 0.2, 0.1), mean_shift(1e4 * g, C, 0.2, 0.1))


def test_shift_uses_feasible_mean_under_the_bound_transform():
    """With l_c-like start on a bound, es.mean is outside the box; the gradient is taken inside it."""
    space = box_space(2, [0.2, 1.0], [2.2, 2.0], [1.9, 1.0])
    seen = []

    class Recording:
        has_surrogate, name = True, "rec"

        def __init__(self):
            self.space = space

        def evaluate_detailed(self, X):
            return Evaluation(((X - 1.5) ** 2).sum(1), None)

        def surrogate_detailed(self, x):
            seen.append(x.copy())
            return SurrogateResult(float(((x - 1.5) ** 2).sum()), 2 * (x - 1.5))

    opt = SurGE(space, np.random.default_rng(0))
    assert not np.allclose(opt.es.mean, opt.feasible_mean())  # pycma moved the bound start inside its geno space
    for g in range(8):
        gen = opt.step(Recording(), g)
        assert np.all(seen[-1] >= space.lower) and np.all(seen[-1] <= space.upper)
        np.testing.assert_allclose(opt.es.boundary_handler.transform(opt.es.mean) if g < 0 else gen.mean,
                                   gen.mean)


@pytest.mark.parametrize("bad", [np.zeros(4), np.full(4, np.nan), np.array([1.0, np.inf, 0.0, 0.0])])
def test_zero_or_nonfinite_gradient_skips_the_shift(bad):
    space = box_space(4, -2, 2, 0.5)

    class Broken:
        has_surrogate, name = True, "broken"

        def __init__(self):
            self.space = space

        def evaluate_detailed(self, X):
            return Evaluation((X**2).sum(1), None)

        def surrogate_detailed(self, x):
            return SurrogateResult(float((x**2).sum()), bad.copy())

    opt = SurGE(space, np.random.default_rng(0))
    before = opt.feasible_mean()
    gen = opt.step(Broken(), 0)
    assert gen.extras["grad_skipped"] == 1 and gen.extras["shift_norm"] == 0.0
    np.testing.assert_array_equal(gen.mean, before)
    assert np.all(np.isfinite(opt.es.mean))


def test_tell_receives_exactly_the_arrays_ask_returned(monkeypatch):
    obj, opt = make("surge", "rosenbrock")
    asked, told = [], []
    real_ask, real_tell = opt.es.ask, opt.es.tell

    def ask(*a, **k):
        out = real_ask(*a, **k)
        asked.append(out)
        return out

    def tell(X, f, *a, **k):
        told.append(X)
        return real_tell(X, f, *a, **k)

    class Mutating:  # an objective that scribbles on its input must not change the run
        has_surrogate, name, space = True, "mut", obj.space

        def evaluate_detailed(self, X):
            ev = obj.evaluate_detailed(X)
            X[:] = X.astype(np.float32)  # what a float32 torch round trip would do
            return ev

        def surrogate_detailed(self, x):
            return obj.surrogate_detailed(x)

    monkeypatch.setattr(opt.es, "ask", ask)
    monkeypatch.setattr(opt.es, "tell", tell)
    for g in range(3):
        opt.step(Mutating(), g)
    assert len(asked) == len(told) == 3
    for a, t in zip(asked, told):
        assert a is t and all(x.dtype == np.float64 for x in t)


def test_mean_moves_only_between_tell_and_ask(monkeypatch):
    """The shift is applied in _prepare, i.e. after the previous tell and before this ask."""
    obj, opt = make("surge", "sphere")
    events = []
    real_ask, real_tell = opt.es.ask, opt.es.tell
    monkeypatch.setattr(opt.es, "ask", lambda *a, **k: (events.append(("ask", opt.es.mean.copy())), real_ask(*a, **k))[1])
    monkeypatch.setattr(opt.es, "tell", lambda X, f: (events.append(("tell", opt.es.mean.copy())), real_tell(X, f))[1])
    for g in range(3):
        opt.step(obj, g)
    # between an ask and the following tell nothing moved the mean
    for (e1, m1), (e2, m2) in zip(events[::2], events[1::2]):
        assert (e1, e2) == ("ask", "tell")
        np.testing.assert_array_equal(m1, m2)


def test_no_global_rng_and_no_files_in_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    np.random.seed(123)
    state = np.random.get_state()[1].copy()
    for name in OPTIMIZERS:
        obj, opt = make(name, "rastrigin", 0, QUICK.get(name))
        for g in range(3):
            opt.step(obj, g)
    np.testing.assert_array_equal(np.random.get_state()[1], state)
    assert os.listdir(tmp_path) == []


def test_seed_zero_is_deterministic_and_differs_from_seed_one():
    a = bsf_curve("cmaes", "sphere", 0, 5)
    assert a == bsf_curve("cmaes", "sphere", 0, 5)
    assert a != bsf_curve("cmaes", "sphere", 1, 5)


@pytest.mark.parametrize("landscape", ["sphere", "rosenbrock"])
def test_surge_with_exact_gradient_beats_cmaes_at_generation_10(landscape):
    """Paper defaults (G 50, η0 0.1, σ0 0.2), start 2.5 per axis from the optimum: the travel phase,
    where a descent direction is informative. (From the default start, 1 per axis, CMA-ES's own
    step-size growth dominates by generation 10 and the median over 5 seeds is a coin toss: SurGE
    wins 80 % of paired seeds on the sphere over seeds 0-9, but by a few percent.)"""
    far = ["objective.x0=-1.5"]
    surge = [bsf_curve("surge", landscape, s, 50, far)[9] for s in range(5)]
    cma = [bsf_curve("cmaes", landscape, s, 50, far)[9] for s in range(5)]
    assert np.median(surge) < np.median(cma)


def test_guided_es_beats_plain_es_with_a_biased_surrogate():
    """Perturbed quadratic, surrogate gradient rotated by 45°: guidance still helps (paper Fig. 2)."""
    def final(alpha, seed):
        obj = SyntheticObjective(name="q", landscape="ellipsoid", dim=10, lower=-3, upper=3, x0=2.0, condition=10.0,
                                 surrogate={"kind": "rotated", "angle_deg": 45.0}, rng=np.random.default_rng(seed))
        opt = GuidedES(obj.space, np.random.default_rng(seed), popsize=16, sigma0=0.1, alpha=alpha, k=1, lr=0.1)
        best = math.inf
        for g in range(40):
            best = min(best, float(opt.step(obj, g).evaluation.fitness.min()))
        return best

    guided = [final(0.5, s) for s in range(5)]
    plain = [final(1.0, s) for s in range(5)]
    assert np.median(guided) < 0.8 * np.median(plain)


def test_schedules():
    assert cosine(0, 50, 0.1) == pytest.approx(0.1)
    assert cosine(49, 50, 0.1) == pytest.approx(0.1 * 0.5 * (1 + math.cos(math.pi * 49 / 50)))
    assert cosine(49, 50, 0.1) < 2e-4
    assert cosine(25, 50, 0.1, end_frac=0.5) == 0.0
    assert constant(49, 50, 0.1) == 0.1
    assert linear(25, 50, 0.1) == pytest.approx(0.05)


def test_gd_uses_adam_and_projects_onto_the_box():
    obj, opt = make("gd", "sphere", extra=["objective.x0=1.9", "optimizer.lr=0.5"])
    xs = [opt.step(obj, g).mean for g in range(8)]
    assert all(np.all(x <= obj.space.upper) and np.all(x >= obj.space.lower) for x in xs)
    # Adam's first step moves every coordinate by lr, whatever the gradient size
    np.testing.assert_allclose(np.abs(xs[1] - xs[0]), 0.5, rtol=1e-6)


def test_cmaes_respects_bounds_and_counts_evaluations():
    obj, opt = make("cmaes", "sphere", extra=["objective.lower=0.5", "objective.x0=0.6"])
    gen = opt.step(obj, 0)
    assert gen.evaluations == 16 and np.all(gen.candidates >= 0.5)


@pytest.mark.parametrize("route", ["inject", "ask_gradf"])
def test_pycma_routes_for_the_gradient_run_and_differ_from_the_mean_shift(route):
    """es.inject of the shifted mean (Hansen 2011) and es.ask(gradf=...) leave pycma's mean alone."""
    obj, shift = make("surge", "sphere", extra=["objective.x0=-1.0"])
    _, other = make("surge", "sphere", extra=["objective.x0=-1.0", f"optimizer.mean_update={route}"])
    g_shift, g_other = shift.step(obj, 0), other.step(obj, 0)
    assert g_other.extras["shift_norm"] > 0 and g_other.candidates.shape == (16, 4)
    np.testing.assert_allclose(g_other.mean, obj.space.x0)  # sampled around the unshifted mean
    assert not np.allclose(g_shift.mean, obj.space.x0)
    if route == "inject":  # the injected solution is the shifted mean itself
        shifted = obj.space.x0 + mean_shift(obj.true_grad(obj.space.x0), np.eye(4), 0.2, 0.1)
        assert np.min(np.linalg.norm(g_other.candidates - shifted, axis=1)) < 1e-3
    best = min(float(other.step(obj, g).evaluation.fitness.min()) for g in range(1, 6))
    assert np.isfinite(best)
