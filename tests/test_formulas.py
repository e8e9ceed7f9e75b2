"""Each form of each formula in objectives/mups/formulas/ on its own against the array form: the scalar
compiled forward bit for bit (the same operations in the same order; where numpy's float64 functions are
libm's, conftest.NUMPY_MATCHES_LIBM), the compiled adjoint's value likewise and its partials against torch
autograd of the array form and a central finite difference; and the numba cache key of a watched file
holds the formula files' hash."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import assert_same_bits_or_rounding
from numba import njit

from objectives.mups import constants as C
from objectives.mups.formulas import FormulaCacheLocator, formulas_stamp
from objectives.mups.formulas import actuation as A
from objectives.mups.formulas import cost as K
from objectives.mups.formulas import spring as S
from objectives.mups.formulas import srb_step as B

BETA, THRESHOLD = S.DEFAULT_SPRING.softplus_beta, S.DEFAULT_SPRING.softplus_threshold


def _designs(rng, P):
    nominal = C.DESIGN_NOMINAL
    return rng.uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (P, 4)) * nominal


@pytest.fixture
def spring_inputs():
    rng = np.random.default_rng(32)
    P = 200
    return rng.uniform(-2.7, -1.2, P), _designs(rng, P)  # knee angles engaging and not, designs in the box


def test_spring_compiled_forward_is_the_array_forms_bits(spring_inputs):
    q, d = spring_inputs
    got = np.array([S.torque(q[p], *d[p], BETA, THRESHOLD) for p in range(q.size)])
    assert (got > 1.0).any() and (got < 1e-3).any()  # engaged (linear past 20 mm) and slack (softplus) knees
    assert_same_bits_or_rounding(got, S.spring_torque(q, d), rtol=1e-12, atol=1e-12)


def test_spring_adjoint_value_and_partials(spring_inputs):
    q, d = spring_inputs
    dtau = np.zeros(4)
    values, partials = np.zeros(q.size), np.zeros((q.size, 4))
    for p in range(q.size):
        values[p] = S.torque_adjoint(q[p], *d[p], BETA, THRESHOLD, dtau)
        partials[p] = dtau
    assert_same_bits_or_rounding(values, S.spring_torque(q, d), rtol=1e-12, atol=1e-12)
    dt = torch.tensor(d, requires_grad=True)
    auto = torch.autograd.grad(S.spring_torque(torch.tensor(q), dt).sum(), dt)[0].numpy()
    np.testing.assert_allclose(partials, auto, rtol=1e-9, atol=1e-9 * np.abs(auto).max())
    h = 1e-6 * d
    for i in range(4):
        up, dn = d.copy(), d.copy()
        up[:, i] += h[:, i]
        dn[:, i] -= h[:, i]
        fd = (S.spring_torque(q, up) - S.spring_torque(q, dn)) / (2 * h[:, i])
        np.testing.assert_allclose(partials[:, i], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


@njit
def _clip_rows(x, lim):
    return np.array([A.clip(v, lim) for v in x])


def test_actuation_compiled_forwards_are_the_array_forms_bits():
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(0, 10, 100), [np.nan, np.inf, -np.inf, 6.0, -6.0, 35.0, -35.0]])
    assert _clip_rows(x, C.ACTION_CLIP).tobytes() == A.clip_action(x).tobytes()
    assert _clip_rows(x, C.TORQUE_CLIP).tobytes() == A.clip_torque(x).tobytes()
    target, q, qd = rng.uniform(-3, 1, 100), rng.uniform(-3, 1, 100), rng.normal(0, 5, 100)
    kp, kd = C.GAINS_OBJECTIVE
    got = np.array([A.pd_to(target[i], q[i], qd[i], kp, kd, C.TORQUE_CLIP) for i in range(100)])
    assert got.tobytes() == A.pd_torque_to(target, q, qd, kp, kd).tobytes()


def test_actuation_adjoint_against_autograd_and_a_finite_difference():
    rng = np.random.default_rng(8)
    P = 300
    a = np.concatenate([rng.normal(0, 5, P - 2), [C.ACTION_CLIP, -C.ACTION_CLIP]])  # inside, clipped, on the bound
    q, qd = rng.uniform(-2.6, -1.3, (P, 2)), rng.normal(0, 5, (P, 2))
    actions = np.column_stack([a, rng.normal(0, 5, P)])
    kp, kd = C.GAINS_OBJECTIVE
    expected = A.pd_torque(q, qd, actions, kp, kd)
    at = torch.tensor(actions, requires_grad=True)
    auto = torch.autograd.grad(A.pd_torque(torch.tensor(q), torch.tensor(qd), at, kp, kd).sum(), at)[0].numpy()
    for i in range(P):
        for j in range(2):
            tm, m_u, m_a = A.pd_adjoint(actions[i, j], C.Q0[j], q[i, j], qd[i, j], kp, kd, C.ACTION_SCALE,
                                        C.ACTION_CLIP, C.TORQUE_CLIP)
            assert tm == expected[i, j]
            g = A.pd_vjp(1.0, m_u, m_a, kp, C.ACTION_SCALE)
            assert g == auto[i, j]
            h = 1e-7
            up, dn = actions[i].copy(), actions[i].copy()
            up[j] += h
            dn[j] -= h
            fd = (A.pd_torque(q[i], qd[i], up, kp, kd)[j] - A.pd_torque(q[i], qd[i], dn, kp, kd)[j]) / (2 * h)
            if abs(abs(actions[i, j]) - C.ACTION_CLIP) > 1e-6 and abs(abs(tm) - C.TORQUE_CLIP) > 1e-4:  # off the kinks
                assert g == pytest.approx(fd, rel=1e-6, abs=1e-6)
    for x in (-40.0, -35.0, 0.3, 35.0, 40.0):  # both ends of the clip pass the gradient, as torch.clamp
        xt = torch.tensor(x, dtype=torch.float64, requires_grad=True)
        grad = torch.autograd.grad(torch.clamp(xt, -35.0, 35.0), xt)[0].item()
        assert A.clip_adjoint(x, 35.0) == (float(torch.clamp(xt.detach(), -35.0, 35.0)), grad)


def _cost_inputs(rng, P):
    tau = rng.normal(0, 15, (P, 2))
    qd_next = rng.normal(0, 8, (P, 2))
    qd_next[0] = -tau[0] * 0.0  # zero power: the mech term's max(·, 0) at its tie
    return tau, qd_next, rng.uniform(0.2, 0.8, P), rng.normal(0, 0.5, P)


@pytest.mark.parametrize("use_log1p", [True, False])
def test_cost_compiled_forward_and_adjoint(use_log1p):
    rng = np.random.default_rng(9)
    P = 200
    cs = K.CostSettings(w_mech=0.7, w_speed=2.5, v_des=0.3, use_log1p=use_log1p)
    tau, qd_next, z, vx = _cost_inputs(rng, P)
    consts = (cs.w_heat, cs.w_mech, cs.w_height, cs.w_speed, cs.z_des, cs.v_des, use_log1p,
              cs.resistance / cs.torque_constant ** 2, cs.dt)
    expected = K.step_costs(tau, z, vx, qd_next, cs)
    args = lambda i: (tau[i, 0], tau[i, 1], qd_next[i, 0], qd_next[i, 1], z[i], vx[i], *consts)
    fw = np.array([K.step_terms(*args(i)) for i in range(P)])
    ad = np.array([K.step_terms_adjoint(*args(i)) for i in range(P)])
    for j, term in enumerate(K.COST_TERMS):
        assert_same_bits_or_rounding(fw[:, j], expected[term], rtol=1e-12, atol=1e-15)
        assert ad[:, j].tobytes() == fw[:, j].tobytes()
    tt, zt, vt = (torch.tensor(a, requires_grad=True) for a in (tau, z, vx))
    total = sum(K.step_costs(tt, zt, vt, torch.tensor(qd_next), cs).values()).sum()
    g_tau, g_z, g_vx = (g.numpy() for g in torch.autograd.grad(total, (tt, zt, vt)))
    g_sq, g_m = ad[:, 4], ad[:, 5]
    mine = np.array([[K.torque_vjp(0.0, tau[i, j], qd_next[i, j], g_sq[i], g_m[i]) for j in range(2)] for i in range(P)])
    np.testing.assert_allclose(mine, g_tau, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ad[:, 6], g_z, rtol=1e-12)
    np.testing.assert_allclose(ad[:, 7], g_vx, rtol=1e-12)
    h = 1e-6
    fd = (sum(K.step_costs(tau[1:] + [h, 0], z[1:], vx[1:], qd_next[1:], cs).values())
          - sum(K.step_costs(tau[1:] - [h, 0], z[1:], vx[1:], qd_next[1:], cs).values())) / (2 * h)
    power = (tau[1:] * qd_next[1:]).sum(-1)
    off = np.abs(power) > 1e-3  # off the mech term's kink
    np.testing.assert_allclose(mine[1:, 0][off], fd[off], rtol=1e-5, atol=1e-7)


def test_srb_step_adjoint_against_autograd_and_a_finite_difference():
    rng = np.random.default_rng(10)
    P = 100
    params = B.SrbParams()
    q = np.column_stack([rng.uniform(-0.5, 1.2, P), rng.uniform(-2.6, -1.4, P)])
    zeros = np.zeros(P)
    state = B.SrbState(*(torch.tensor(a) for a in (zeros, rng.uniform(0.3, 0.6, P), rng.normal(0, 0.1, P),
                                                   rng.normal(0, 0.5, P), rng.normal(0, 1, P), rng.normal(0, 1, P))),
                       q=torch.tensor(q), qd=torch.tensor(rng.normal(0, 3, (P, 2))))
    design = torch.tensor(_designs(rng, P))
    contact = torch.tensor(rng.integers(0, 2, P).astype(float))
    tau_m = rng.normal(0, 20, (P, 2))  # some beyond the ±35 clip with the spring
    g_z, g_vx = rng.normal(0, 1, P), rng.normal(0, 1, P)
    tt = torch.tensor(tau_m, requires_grad=True)

    def loss(t):
        nxt, _ = B.srb_step(state, t, design, params, contact=contact)
        return nxt.z * torch.tensor(g_z) + nxt.vx * torch.tensor(g_vx)

    auto = torch.autograd.grad(loss(tt).sum(), tt)[0].numpy()
    ts = S.spring_torque(q[:, 1], design.numpy())
    mine = np.array([B.step_vjp(g_z[i], g_vx[i], tau_m[i, 0], tau_m[i, 1] + ts[i], q[i, 0], q[i, 1], contact[i].item(),
                                params.thigh_length, params.shank_length, params.mass, params.dt, params.torque_clip)
                     for i in range(P)])
    assert (mine == 0).any() and (mine != 0).any()  # clipped or airborne rows and others
    np.testing.assert_allclose(mine, auto, rtol=1e-12, atol=1e-15)
    h = 1e-6
    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        with torch.no_grad():
            fd = ((loss(torch.tensor(tau_m + step)) - loss(torch.tensor(tau_m - step))) / (2 * h)).numpy()
        inside = np.abs(np.abs(tau_m[:, j] + (ts if j else 0)) - params.torque_clip) > 1e-3
        np.testing.assert_allclose(mine[inside, j], fd[inside], rtol=1e-6, atol=1e-9)


def test_a_watched_files_cache_key_holds_the_formulas_hash():
    loc = FormulaCacheLocator.from_function(S.torque.py_func, S.__file__)
    assert loc is not None and loc.get_source_stamp()[1] == formulas_stamp()
    assert FormulaCacheLocator.from_function(test_a_watched_files_cache_key_holds_the_formulas_hash, __file__) is None


def test_actor_layer_adjoint_against_autograd():
    from objectives.mups.formulas.actor import back, elu

    rng = np.random.default_rng(11)
    n_in, n_out = 37, 21  # not multiples of 8: both of back's loops
    W = rng.normal(0, 0.3, (n_out, n_in))  # the next layer's weights, stored (out, in)
    y = rng.normal(0, 1.5, n_in)  # this layer's pre-activation, both sides of 0
    g_out = rng.normal(0, 1, n_out)
    g_in = np.zeros(n_in)
    back(W, g_out, elu(y), g_in)
    yt = torch.tensor(y, requires_grad=True)
    z = torch.nn.functional.elu(yt) @ torch.tensor(W).T
    auto = torch.autograd.grad(z @ torch.tensor(g_out), yt)[0].numpy()
    np.testing.assert_allclose(g_in, auto, rtol=1e-12, atol=1e-14)
    h = 1e-7
    fd = np.array([((elu(y + h * e) @ W.T - elu(y - h * e) @ W.T) @ g_out) / (2 * h) for e in np.eye(n_in)])
    np.testing.assert_allclose(g_in, fd, rtol=1e-6, atol=1e-8)
