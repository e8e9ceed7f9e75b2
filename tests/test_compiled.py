"""The control loop inside MuJoCo's C threads (objectives/mups/compiled.py, compiled_kernels.py, formulas/actor.py).

What is tested: each scalar kernel gives the numpy formula's bits (knee command, reference policy,
learned policy; NaN included); a compiled rollout is the Python loop's (objective.sim.compiled=false)
bit for bit, fitness included, for both policies at 1 and 2 threads, with a diverging and a falling
design in the batch. "Bit for bit" holds where numpy's float64 exp/log1p/expm1/tanh are libm's
(``conftest.NUMPY_MATCHES_LIBM``); on a CPU where numpy has its own AVX-512 kernels for them (measured on
an AVX-512 AMD EPYC: fitness within 4e-14 relative, states within 2e-9 relative over 100 steps) the same
tests hold to rounding — the discrete outcome (contacts, falls, divergence, the failure step and
reason) still exactly; the callback is installed only during a rollout, refuses to replace another
component's callback (one ConfigError line), and leaves models it does not know alone; the C floor's
replay of the recorded controls reproduces the trajectory.
"""
from __future__ import annotations

import contextlib
import math
import os
from functools import partial

import mujoco
import numpy as np
import pytest
from conftest import NUMPY_MATCHES_LIBM, assert_same_bits_or_rounding
from numba import njit

from objectives.mups import acceleration, sim
from objectives.mups import constants as C
from objectives.mups.compiled_kernels import knee_kernel, reference_kernel
from objectives.mups.formulas.actor import (
    ELU_INLINE,
    ELU_LIBM,
    check_set,
    dense_layer,
    elu_mode,
    expm1_nonpositive,
    learned_kernel,
    matches_libm,
    weight_storage,
)
from objectives.mups.formulas.scalar import fma, np_max, np_min
from objectives.mups.learned.checkpoint import FORWARD
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import FunctionPolicy, ReferencePolicy
from objectives.mups.trajectory import Observation
from objectives.space import ConfigError

BROKEN = np.array([1.0, 1.0, 0.1, 1.0])  # l_r = 0.01 m: the spring's square root goes imaginary (diverges)
FIELDS = ("base", "base_vel", "q", "qd", "contact", "angmom", "com", "action", "tau_motor_sim", "tau_spring_sim",
          "fell", "diverged", "fail_step")
DISCRETE = ("contact", "fell", "diverged", "fail_step")


def _states(rng, P):
    q = np.column_stack([rng.uniform(-0.5, 0.5, P), rng.uniform(0.2, 0.7, P), rng.uniform(-0.5, 0.5, P),
                         rng.uniform(-0.6, 1.57, P), rng.uniform(-2.6, -1.3, P)])
    v = rng.normal(0.0, 3.0, (P, 5))
    x = np.column_stack([rng.integers(0, 2, P), rng.normal(0, 0.1, P), rng.normal(0, 0.05, (P, 2))]).astype(float)
    return q, v, x


def _obs(q, v, x):
    return Observation(q[:, 0:3], v[:, 0:3], q[:, 3:5], v[:, 3:5], x[:, 0], x[:, 1], x[:, 2:4])


def _rows(kernel):
    @njit
    def run(q, v, x, d, aux, step, last, out):
        for p in range(q.shape[0]):
            kernel(q[p], v[p], x[p], d[p], aux[p], step, last[p], out[p])
    return run


@pytest.fixture(scope="module")
def objective():
    return MupsObjective(threads=1)


def test_kernels_equal_the_numpy_formulas_bit_for_bit(objective):
    rng = np.random.default_rng(5)
    P = 64
    q, v, x = _states(rng, P)
    design = objective.full_design(rng.uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (P, 4)))
    design[0] = objective.full_design(BROKEN[None])[0]  # NaN spring torque
    kp, kd = objective.sim_settings.kp_kd
    spring = objective.sim_settings.spring
    target = rng.uniform(-2.6, -1.3, P)
    knee = knee_kernel(kp, kd, spring)
    got = np.array([knee(q[p, 4], v[p, 4], target[p], *design[p]) for p in range(P)])
    with np.errstate(invalid="ignore"):
        expected = sim.knee_command(q[:, 4], v[:, 4], target, design, kp, kd, spring)
    assert np.isnan(expected[0])
    assert_same_bits_or_rounding(got, expected, rtol=1e-12, atol=1e-12)

    out = np.zeros((P, 2))
    with np.errstate(invalid="ignore"):
        _rows(reference_kernel(objective.policy.params))(q, v, x, design, np.zeros((P, 1)), np.zeros(1),
                                                         np.zeros((P, 2)), out)
        expected = sim.clipped_action(lambda o, d: objective.policy.act(o, d, None), _obs(q, v, x), design)
    assert_same_bits_or_rounding(out, np.ascontiguousarray(expected), rtol=1e-12, atol=1e-12)


def _learned_inputs(obj, policy, seed: int, P: int = 32):
    """Random states, ``obj``'s designs and last actions of P rows for a learned kernel, the policy reset to
    the designs; returns (q, v, x, design, last, the policy's CompiledKernel)."""
    rng = np.random.default_rng(seed)
    q, v, x = _states(rng, P)
    design = obj.full_design(rng.uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (P, 4)))
    last = rng.uniform(-6, 6, (P, 2))
    policy.reset(design)
    return q, v, x, design, last, acceleration.compiled_kernel(policy)


@pytest.mark.parametrize("speed", [0.0, 0.3])
def test_learned_kernel_equals_the_numpy_step_bit_for_bit(speed):
    """With the co-design command 0 and with a forward command (mups_forward's v_des: frame entry 10)."""
    obj = MupsObjective(policy=LearnedPolicy.from_task, threads=1)
    policy = LearnedPolicy(obj.policy.actor, forward_speed=speed)
    q, v, x, design, last, spec = _learned_inputs(obj, policy, 6)
    P = design.shape[0]
    assert spec.key[-1] == (speed, 0.0, 0.0)  # one kernel per command: it is compiled in
    kernel, width = learned_kernel(policy.numpy_actor.body, policy.numpy_actor.out, policy.commands)
    aux = spec.aux(design)
    assert aux.shape == (P, width)
    rows = _rows(kernel)  # one numba wrapper for the three steps
    for k in (0, 7, 19):
        step = spec.step(20)[k]
        out = np.zeros((P, 2))
        rows(q, v, x, design, aux, step, last, out)
        expected = policy.query(_obs(q, v, x), design, k, last)
        assert_same_bits_or_rounding(out, np.ascontiguousarray(expected), rtol=1e-12, atol=1e-12, msg=str(k))
    still = LearnedPolicy(obj.policy.actor).query(_obs(q, v, x), design, 19, last)
    assert np.array_equal(still, expected) == (speed == 0.0)  # the command reaches the actor


def test_learned_kernel_with_either_elu_gives_the_same_actions():
    """The whole learned kernel step (frame, three layers, output) with the inlined expm1 and with the C
    library's calls: the same actions bit for bit on random states (where the inlined one is used), so a
    machine whose check fails (the kernel falls back, elu_mode) computes what this one does."""
    if not matches_libm():
        pytest.skip("expm1_nonpositive does not match this C library's expm1: only the C library's calls are used")
    obj = MupsObjective(policy=LearnedPolicy.from_task, threads=1)
    policy = obj.policy
    q, v, x, design, last, spec = _learned_inputs(obj, policy, 16)
    P = design.shape[0]
    assert spec.key[3] == elu_mode() == ELU_INLINE  # the ELU is part of the kernel's key (one callback each)
    outs = []
    for elu in (ELU_LIBM, ELU_INLINE):
        kernel = spec.build() if elu == ELU_INLINE else learned_kernel(policy.numpy_actor.body, policy.numpy_actor.out,
                                                                       policy.commands, elu=elu)[0]
        rows, out = _rows(kernel), np.zeros((3, P, 2))
        for i, k in enumerate((0, 7, 19)):
            rows(q, v, x, design, spec.aux(design), spec.step(20)[k], last, out[i])
        outs.append(out)
    assert outs[0].tobytes() == outs[1].tobytes()


@njit(nogil=True, error_model="numpy")
def _plain_layer(x, W, b):
    """ELU(x @ W + b) as the learned kernel computed it before its ELU lists: each output an FMA chain over
    the inputs in order, then one branch per unit (the reference the lists must equal bit for bit)."""
    out = np.zeros(W.shape[1])
    for j in range(W.shape[1]):
        acc = 0.0
        for i in range(W.shape[0]):
            acc = fma(x[i], np.float64(W[i, j]), acc)
        y = acc + b[j]
        if not y > 0.0:
            y = np_max(y, math.expm1(np_min(y, 0.0)))
        out[j] = y
    return out


@pytest.mark.parametrize("elu", [ELU_LIBM, ELU_INLINE])
def test_dense_layer_float32_storage_and_elu_are_the_plain_layers_bits(elu):
    """The shipped body's layers (float32 values, stored float32 by weight_storage) and the same layers moved
    off the float32 grid (stored float64): dense_layer equals the plain FMA-chain layer with a branch per unit
    and the C library's expm1 bit for bit, with either ELU (the sorted libm calls, and the inlined expm1
    where it matches this process's libm), on inputs whose pre-activations fall in every class of the
    ELU (positive, each of expm1's three paths, NaN, ±inf, -0.0), and numpy's `x @ W + b` ELU to rounding."""
    if elu == ELU_INLINE and not matches_libm():
        pytest.skip("expm1_nonpositive does not match this C library's expm1: the kernel uses its calls")
    from objectives.mups.formulas.actor import NumpyActor
    from objectives.mups.formulas.actor import elu as _elu
    from objectives.mups.learned.checkpoint import load_actor

    body = NumpyActor(load_actor("policy.pt")[0]).body
    rng = np.random.default_rng(11)
    for w, b in body:
        W32 = weight_storage(w)
        off_grid = np.asarray(w, dtype=float) * (1.0 + 2.0 ** -30)
        assert W32.dtype == np.float32 and weight_storage(off_grid).dtype == np.float64
        n_in, n = W32.shape
        X = rng.normal(0.0, 1.5, (32, n_in))
        X[0, 0], X[1, 1], X[2, :], X[3, 0] = np.nan, np.inf, 0.0, -np.inf
        for W in (W32, weight_storage(off_grid)):
            bias = np.asarray(b, dtype=float)
            pre = X @ W.astype(float) + bias
            assert (pre > 0).any() and (pre < -1.5 * np.log(2)).any() and ((pre < 0) & (pre > -0.5 * np.log(2))).any()
            aux = np.zeros(n_in + n + 3 * n)
            for r in range(X.shape[0]):
                aux[:n_in] = X[r]
                dense_layer(aux, 0, n_in, n_in, W, bias, elu, n_in + n)
                plain = _plain_layer(X[r], W, bias)
                assert aux[n_in:n_in + n].tobytes() == plain.tobytes(), r
                if W.dtype == np.float32:  # widening is exact: the float64 copy of the same values, same bits
                    aux64 = aux.copy()
                    dense_layer(aux64, 0, n_in, n_in, W.astype(float), bias, elu, n_in + n)
                    assert aux64[n_in:n_in + n].tobytes() == plain.tobytes(), r
            with np.errstate(invalid="ignore"):
                expected = _elu(X @ W.astype(float) + bias)
            aux[:n_in] = X[-1]
            dense_layer(aux, 0, n_in, n_in, W, bias, elu, n_in + n)
            assert_same_bits_or_rounding(aux[n_in:n_in + n], expected[-1], rtol=1e-12, atol=1e-12)


@njit
def _inline_and_libm_expm1(xs):
    out = np.empty((2, xs.shape[0]))
    for i in range(xs.shape[0]):
        out[0, i], out[1, i] = expm1_nonpositive(xs[i]), math.expm1(xs[i])
    return out


def test_inline_expm1_is_the_c_librarys_where_the_kernel_uses_it():
    """expm1_nonpositive against the C library's expm1 on arguments the check set does not hold (another
    seed, 10x as many, a log-uniform sweep of every binade from 1e-320 to 800): the same bits (NaN for NaN)
    wherever matches_libm() says so, and then the actor's ELU is the inlined one; where the check fails,
    the kernel calls the C library (elu_mode)."""
    rng = np.random.default_rng(2026)
    xs = np.concatenate([check_set(seed=99, n=600_000), -np.exp(rng.uniform(np.log(1e-320), np.log(800.0), 10 ** 6))])
    got, libm = _inline_and_libm_expm1(xs)
    same = (got.view(np.int64) == libm.view(np.int64)) | (np.isnan(got) & np.isnan(libm))
    import platform

    with open("/proc/cpuinfo") if os.path.exists("/proc/cpuinfo") else contextlib.nullcontext(None) as f:
        fma_cpu = f is not None and " fma " in f.read()
    if platform.machine() == "x86_64" and platform.libc_ver() == ("glibc", "2.36") and fma_cpu:
        assert matches_libm()  # the build it was transcribed from (this project's CI machines): it must match
    if matches_libm():
        assert same.all(), xs[~same][:5]
        assert elu_mode() == ELU_INLINE
    else:
        assert elu_mode() == ELU_LIBM


@pytest.mark.parametrize("policy,threads", [("reference", 1), ("reference", 2), ("learned", 1), ("learned", 2),
                                            ("learned_forward", 1)])
def test_compiled_loop_equals_the_python_loop(policy, threads):
    """Every record and the fitness, a diverging (BROKEN) and random designs in the batch: bit for bit
    with the reference policy; with the learned one bit for bit except where numpy's matmul is not
    an FMA chain (OpenBLAS's kernel for the last row of an odd batch, and P = 1: ~1e-15 relative),
    so there within 1e-9 relative (the issue's bar)."""
    factory = {"reference": ReferencePolicy.from_task, "learned": LearnedPolicy.from_task,
               "learned_forward": partial(LearnedPolicy.from_task, checkpoint=str(FORWARD))}[policy]
    cost = {"v_des": 0.3, "w_speed": 1.0} if policy == "learned_forward" else None  # mups_forward's command
    fast = MupsObjective(threads=threads, policy=factory, n_steps=60, cost=cost)
    slow = MupsObjective(threads=threads, policy=factory, n_steps=60, cost=cost, sim={"compiled": False})
    rng = np.random.default_rng(7)
    X = np.vstack([rng.uniform(fast.space.lower, fast.space.upper, (5, 4)), BROKEN, [[0.2, 1.2, 0.8, 2.0]]])
    a, b = fast.rollout(X), slow.rollout(X)
    assert a.diverged[5] and a.reason == b.reason
    exact = slice(None) if policy == "reference" else slice(0, 5)  # 6th: rerun at P = 1; 7th: odd-row kernel
    for field in FIELDS:
        fa, fb = getattr(a, field), getattr(b, field)
        if NUMPY_MATCHES_LIBM:
            assert fa[exact].tobytes() == fb[exact].tobytes(), field
        if field in DISCRETE:
            assert fa.tobytes() == fb.tobytes(), field
        np.testing.assert_allclose(fa, fb, rtol=1e-9 if NUMPY_MATCHES_LIBM else 1e-7, atol=1e-9, err_msg=field)
    ea, eb = fast.evaluate_detailed(X), slow.evaluate_detailed(X)
    if NUMPY_MATCHES_LIBM:
        assert ea.fitness[exact].tobytes() == eb.fitness[exact].tobytes()
    np.testing.assert_allclose(ea.fitness, eb.fitness, rtol=1e-9, atol=0)
    assert mujoco.get_mjcb_control() is None  # uninstalled after every rollout


def test_contact_falls_and_the_pitch_limit_are_the_python_loops():
    """The callback's failure codes (trajectory.step_failure, the pitch limit through the header), with the
    default policy (no other callback to compile): with a 3-rad pitch limit one design falls on a
    shank contact at the Python loop's step with its reason and the other does not fall; with a 0.05-rad
    limit both fail beyond the pitch at the Python loop's steps."""
    X = np.array([[1.44, 1.198, 1.369, 1.46], [1.0, 1.0, 1.0, 1.0]])
    reasons = []
    for limit in (3.0, 0.05):
        fast = MupsObjective(threads=1, sim={"pitch_limit": limit})
        slow = MupsObjective(threads=1, sim={"compiled": False, "pitch_limit": limit})
        a = fast.simulator.rollout(fast.full_design(X), fast.policy, 100)
        b = slow.simulator.rollout(slow.full_design(X), slow.policy, 100)
        assert a.reason == b.reason
        for field in DISCRETE:
            assert getattr(a, field).tobytes() == getattr(b, field).tobytes(), field
        reasons += a.reason
    assert reasons[0].endswith("contact on Shank") and reasons[1] == ""
    assert all("pitch -0.0" in r or "pitch +0.0" in r for r in reasons[2:]), reasons


def test_fall_is_the_python_loops(objective):
    """A policy that collapses the leg falls at the same step with the same reason in both loops."""
    slow = MupsObjective(threads=1, sim={"compiled": False})
    X = np.stack([np.ones(4), [1.5, 0.9, 1.2, 1.5]])
    push = objective.policy.params.__class__(**{**objective.policy.params.__dict__, "pitch_kp": -40.0})
    bad = ReferencePolicy(push)
    a = objective.simulator.rollout(objective.full_design(X), bad, 100)
    b = slow.simulator.rollout(slow.full_design(X), bad, 100)
    assert a.fell.any() and a.reason == b.reason
    for field in FIELDS:
        if field in DISCRETE:
            assert getattr(a, field).tobytes() == getattr(b, field).tobytes(), field
        else:
            assert_same_bits_or_rounding(getattr(a, field), getattr(b, field), rtol=1e-7, msg=field)


def test_policy_without_kernel_runs_the_python_loop(objective):
    hold = FunctionPolicy(lambda obs, d: obs.q * 0.0, name="hold")
    tr = objective.simulator.rollout(objective.full_design(np.ones((2, 4))), hold, 10)
    assert np.isfinite(tr.q).all() and not tr.failed.any()


def test_foreign_callback_is_refused_in_one_line_and_kept(objective):
    def foreign(m, d):
        pass

    mujoco.set_mjcb_control(foreign)
    try:
        with pytest.raises(ConfigError, match=r"^objective\.sim\.compiled: another mjcb_control") as err:
            objective.evaluate(np.ones((2, 4)))
        assert "\n" not in str(err.value)
        assert mujoco.get_mjcb_control() is foreign
    finally:
        mujoco.set_mjcb_control(None)


def test_callback_leaves_unknown_models_alone(objective):
    """While installed, the callback is a no-op for a model that is not one of the batch's."""
    objective.evaluate(np.ones((2, 4)))  # builds the callback
    key = next(iter(__import__("objectives.mups.compiled", fromlist=["_CALLBACKS"])._CALLBACKS.values()))
    m = sim.load_model()
    d0, d1 = mujoco.MjData(m), mujoco.MjData(m)
    for d in (d0, d1):
        d.ctrl[:] = (0.5, -1.0, 0.3)
    for _ in range(20):
        mujoco.mj_step(m, d0)
    mujoco.set_mjcb_control(key.ctypes)
    try:
        for _ in range(20):
            mujoco.mj_step(m, d1)
    finally:
        mujoco.set_mjcb_control(None)
    assert d0.qpos.tobytes() == d1.qpos.tobytes() and d1.ctrl.tolist() == [0.5, -1.0, 0.3]


def test_replaying_the_recorded_controls_reproduces_the_rollout(objective):
    """The bench's C floor replays what the callback applied: the same states, without the callback."""
    design = objective.full_design(np.stack([np.ones(4), [1.5, 0.9, 1.2, 1.5]]))
    rec, batch = objective.simulator.compiled_records(design, objective.policy, 30, record_ctrl=True)
    state = batch.replay(rec["ctrl"], record=True)
    qpos = state[:, C.DECIMATION - 1::C.DECIMATION, 1:6][:, :31]  # after each control step (warm-up first)
    assert qpos.tobytes() == np.ascontiguousarray(rec["q"]).tobytes()


def test_training_env_steps_through_the_compiled_path_with_the_same_physics():
    """HopperEnv under objective.sim.compiled: PD targets and knee command in MuJoCo's threads
    (Batch.step with the env callback, one MjModel per env), the Python control step's states and
    rewards bit for bit, resets included."""
    from objectives.mups.learned.env import HopperEnv
    from objectives.mups.sim import SimSettings

    runs = []
    for compiled in (True, False):
        env = HopperEnv(6, episode_length=30, seed=0, sim=SimSettings(compiled=compiled), threads=2)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(40):
            _, reward, done, _ = env.step(rng.uniform(-3, 3, (6, 2)))
            out += [env.ws.qpos.copy(), env.ws.qvel.copy(), reward.numpy().copy(), done.numpy().copy()]
        assert (env.ws._stepper is not None) == compiled
        runs.append((b"".join(a.tobytes() for a in out), len(env.finished_returns)))
    assert runs[0] == runs[1] and runs[0][1] > 0
    assert mujoco.get_mjcb_control() is None
