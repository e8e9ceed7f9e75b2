"""Kino-SRB one-step dynamics (objectives/mups/formulas/srb_step.py) against facts §6 and against itself."""
import math

import mujoco
import numpy as np
import pytest
import torch

from objectives.mups.formulas.srb_step import (
    SrbParams,
    SrbState,
    foot_position_body,
    leg_jacobian,
    model_inertia_at_default_pose,
    srb_step,
)

F64 = torch.float64
NOMINAL = (4115.0, 0.138, 0.10, 0.02)
INIT_4D = (8000.0, 0.11, 0.13, 0.02)
KP_SURROGATE, ACTION_SCALE = 40.0, 0.25  # facts §2


def t(v):
    return torch.as_tensor(v, dtype=F64)


def standing_state(z=0.27, **kw):
    fields = dict(x=t(0.0), z=t(z), pitch=t(0.0), vx=t(0.0), vz=t(0.0), pitch_rate=t(0.0),
                  q=t([0.9, -1.8]), qd=t([0.0, 0.0]))
    fields.update({k: t(v) for k, v in kw.items()})
    return SrbState(**fields)


# ---------------------------------------------------------------- worked checks (facts §6)

def test_worked_check_zero_action_nominal():
    nxt, info = srb_step(standing_state(), t([0.0, 0.0]), t(NOMINAL), SrbParams.original())
    np.testing.assert_allclose(info.tau_total, [0.0, 5.4053], atol=1e-4)
    assert info.foot_world[1].item() == pytest.approx(-0.00351, abs=1e-5)
    assert info.contact.item() == 1.0
    np.testing.assert_allclose(info.grf, [0.0, 31.366], atol=1e-3)
    assert (nxt.vz / 0.02).item() == pytest.approx(2.736, abs=1e-3)
    assert nxt.z.item() == pytest.approx(0.27109, abs=1e-5)
    assert nxt.pitch.item() == 0.0 and nxt.x.item() == 0.0


def test_worked_check_action_one_minus_one():
    tau_m = KP_SURROGATE * ACTION_SCALE * t([1.0, -1.0])
    np.testing.assert_allclose(tau_m, [10.0, -10.0])
    nxt, info = srb_step(standing_state(), tau_m, t(NOMINAL), SrbParams.original())
    np.testing.assert_allclose(info.tau_total, [10.0, -4.5947], atol=1e-4)
    np.testing.assert_allclose(info.grf, [36.562, -55.676], atol=1e-3)
    assert (nxt.pitch_rate / 0.02).item() == pytest.approx(-200.0, abs=1e-6)
    assert nxt.z.item() == pytest.approx(0.25717, abs=1e-5)
    assert nxt.pitch.item() == pytest.approx(-0.08, abs=1e-9)


def test_worked_check_4d_initial_design():
    nxt, info = srb_step(standing_state(), t([0.0, 0.0]), t(INIT_4D), SrbParams.original())
    assert info.tau_total[1].item() == pytest.approx(11.896, abs=1e-3)
    assert info.grf[1].item() == pytest.approx(69.031, abs=1e-3)
    assert nxt.z.item() == pytest.approx(0.27712, abs=1e-5)


def test_joint_state_passes_through_and_torque_is_clipped():
    state = standing_state(q=[0.3, -2.2], qd=[1.5, -2.0])
    nxt, info = srb_step(state, t([50.0, 40.0]), t(INIT_4D), SrbParams.original())
    assert nxt.q is state.q and nxt.qd is state.qd
    np.testing.assert_allclose(info.tau_total, [35.0, 35.0])


# ---------------------------------------------------------------- kinematics

@pytest.mark.parametrize("q", [(0.9, -1.8), (-0.4, -1.4), (1.4, -2.5)])
def test_jacobian_matches_autograd(q):
    q = t(q)
    auto = torch.autograd.functional.jacobian(foot_position_body, q)
    torch.testing.assert_close(leg_jacobian(q), auto, rtol=1e-12, atol=1e-12)
    det = torch.linalg.det(leg_jacobian(q))
    assert det.item() == pytest.approx(-0.22 * 0.22 * math.sin(q[1].item()), rel=1e-12)


def test_pitch_sign_convention():
    """Positive pitch turns body +x toward world −z: a foot below the hip swings toward −x."""
    state = standing_state(z=1.0, pitch=0.3)
    _, info = srb_step(state, t([0.0, 0.0]), t(NOMINAL), SrbParams.original())
    rb = foot_position_body(state.q)  # (0, −0.2737) at the default pose
    assert info.foot_world[0].item() == pytest.approx(rb[1].item() * math.sin(0.3), rel=1e-12)
    assert info.foot_world[0].item() < 0.0


# ---------------------------------------------------------------- contact

def test_no_contact_only_gravity_acts():
    state = standing_state(z=0.5, pitch=0.1, vx=0.3, vz=-0.2, pitch_rate=0.7)
    nxt, info = srb_step(state, t([10.0, -10.0]), t(INIT_4D), SrbParams.original())
    dt, g = 0.02, 9.81
    assert info.contact.item() == 0.0
    np.testing.assert_array_equal(info.grf, [0.0, 0.0])
    assert nxt.vx.item() == pytest.approx(0.3) and nxt.pitch_rate.item() == pytest.approx(0.7)
    assert nxt.vz.item() == pytest.approx(-0.2 - g * dt, rel=1e-12)
    assert nxt.z.item() == pytest.approx(0.5 + (-0.2 - g * dt) * dt, rel=1e-12)
    assert nxt.x.item() == pytest.approx(0.3 * dt, rel=1e-12)
    assert nxt.pitch.item() == pytest.approx(0.1 + 0.7 * dt, rel=1e-12)


def test_contact_override_replaces_the_8mm_rule():
    p = SrbParams.original()
    low, high = standing_state(z=0.27), standing_state(z=0.5)
    _, own = srb_step(low, t([0.0, 0.0]), t(NOMINAL), p)
    _, forced_off = srb_step(low, t([0.0, 0.0]), t(NOMINAL), p, contact=t(0.0))
    _, forced_on = srb_step(high, t([0.0, 0.0]), t(NOMINAL), p, contact=torch.tensor(True))
    assert own.contact.item() == 1.0
    np.testing.assert_array_equal(forced_off.grf, [0.0, 0.0])
    torch.testing.assert_close(forced_on.grf, own.grf)


# ---------------------------------------------------------------- options

def test_rotate_grf_applies_body_to_world_rotation():
    state = standing_state(pitch=0.2)
    tau_m = t([4.0, -6.0])
    _, body = srb_step(state, tau_m, t(NOMINAL), SrbParams(), contact=t(1.0))
    _, world = srb_step(state, tau_m, t(NOMINAL), SrbParams(rotate_grf=True), contact=t(1.0))
    fx, fz = body.grf
    c, s_ = math.cos(0.2), math.sin(0.2)
    torch.testing.assert_close(world.grf, torch.stack((fx * c + fz * s_, -fx * s_ + fz * c)))


def test_com_offset_moves_the_com_ballistically_in_flight():
    """With an offset CoM the hip point swings around it; the CoM itself falls freely."""
    params = SrbParams(com_offset=(-0.03, 0.02))
    state = standing_state(z=1.0, pitch=0.1, vx=0.4, vz=0.5, pitch_rate=3.0)

    def com(s):
        ox, oz = params.com_offset
        c, s_ = torch.cos(s.pitch), torch.sin(s.pitch)
        return s.x + ox * c + oz * s_, s.z - ox * s_ + oz * c

    states = [state]
    for _ in range(3):
        states.append(srb_step(states[-1], t([0.0, 0.0]), t(NOMINAL), params)[0])
    xs, zs = zip(*(com(s) for s in states))
    dt, g = params.dt, params.gravity
    vx_com = [(b - a) / dt for a, b in zip(xs, xs[1:])]
    vz_com = [(b - a) / dt for a, b in zip(zs, zs[1:])]
    torch.testing.assert_close(vx_com[1], vx_com[0])
    torch.testing.assert_close(vx_com[2], vx_com[0])
    torch.testing.assert_close(vz_com[1] - vz_com[0], t(-g * dt))
    assert states[-1].pitch_rate.item() == pytest.approx(3.0)


# ---------------------------------------------------------------- batching

def random_batch(shape, seed=0):
    gen = torch.Generator().manual_seed(seed)
    u = lambda lo, hi, *extra: lo + (hi - lo) * torch.rand(*shape, *extra, generator=gen, dtype=F64)
    q = torch.stack((u(-0.5, 1.5), u(-2.6, -1.3)), dim=-1)
    state = SrbState(x=u(-1, 1), z=u(0.22, 0.32), pitch=u(-0.3, 0.3), vx=u(-1, 1),
                     vz=u(-1, 1), pitch_rate=u(-2, 2), q=q, qd=u(-5, 5, 2))
    tau_m = u(-20, 20, 2)
    return state, tau_m


@pytest.mark.parametrize("params", [SrbParams.original(),
                                    SrbParams(com_offset=(-0.008, 0.014), rotate_grf=True)])
def test_batched_call_equals_per_element_calls(params):
    P, N = 3, 5
    state, tau_m = random_batch((P, N))
    design = torch.stack([t(NOMINAL), t(INIT_4D), t((5570.0, 0.135, 0.12, 0.03))])[:, None, :]
    nxt, info = srb_step(state, tau_m, design, params)
    assert 0 < info.contact.sum() < P * N  # both regimes present
    for i in range(P):
        for j in range(N):
            s_ij = SrbState(*(f[i, j] for f in state))
            n_ij, info_ij = srb_step(s_ij, tau_m[i, j], design[i, 0], params)
            for a, b in zip(n_ij, nxt):
                torch.testing.assert_close(a, b[i, j], rtol=1e-14, atol=0.0)
            torch.testing.assert_close(info_ij.grf, info.grf[i, j], rtol=1e-14, atol=0.0)


# ---------------------------------------------------------------- gradients

def rollout(design, tau_m, steps, params, state):
    """The SRB fed back on itself; scalar read-out of every base state component."""
    for _ in range(steps):
        state, _ = srb_step(state, tau_m, design, params)
    weights = (1.0, 3.0, 0.5, 0.2, 0.7, 0.1)
    return sum(w * v for w, v in zip(weights, state[:6]))


@pytest.mark.parametrize("steps", [1, 5])
@pytest.mark.parametrize("params", [SrbParams.original(),
                                    SrbParams(com_offset=(-0.008, 0.014), rotate_grf=True)])
def test_autodiff_matches_central_differences_on_raw_design(steps, params):
    state = standing_state(z=0.25, pitch=0.05, vx=0.2, vz=-0.1, pitch_rate=0.3, q=[0.8, -1.9])
    tau_m = t([3.0, -2.0])
    design = t(INIT_4D).requires_grad_(True)
    value = rollout(design, tau_m, steps, params, state)
    (grad,) = torch.autograd.grad(value, design)
    # the force path, not the trivial flight path, is differentiated
    assert srb_step(state, tau_m, design, params)[1].contact.item() == 1.0

    eps = 1e-6
    fd = torch.empty(4, dtype=F64)
    with torch.no_grad():
        for k in range(4):
            e = torch.zeros(4, dtype=F64)
            e[k] = eps
            base = design.detach()
            fd[k] = (rollout(base + e, tau_m, steps, params, state)
                     - rollout(base - e, tau_m, steps, params, state)) / (2 * eps)
    assert grad.abs().max() > 1e-3
    torch.testing.assert_close(grad, fd, rtol=1e-4, atol=1e-6)
    # k_s's raw gradient (~1e-4 per N/m) is near atol; in normalised units it is not.
    nominal = t(NOMINAL)
    torch.testing.assert_close(grad * nominal, fd * nominal, rtol=1e-4, atol=1e-6)


def test_gradcheck_wrt_state_torque_and_design():
    params = SrbParams(com_offset=(-0.008, 0.014), rotate_grf=True)
    state, tau_m = random_batch((4,), seed=1)
    design = t(NOMINAL).expand(4, 4).clone()

    def f(x, z, pitch, vx, vz, wy, q, qd, tau, d):
        nxt, info = srb_step(SrbState(x, z, pitch, vx, vz, wy, q, qd), tau, d, params)
        return (*nxt[:6], info.grf)

    inputs = tuple(v.clone().requires_grad_(True) for v in (*state, tau_m, design))
    assert torch.autograd.gradcheck(f, inputs)


# ---------------------------------------------------------------- from_model

MUPS_LIKE_MJCF = """
<mujoco model="mups_v2_inertia_only">
  <worldbody>
    <body name="Torso" pos="0 0 0.3">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_z" type="slide" axis="0 0 1"/>
      <joint name="pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="-3.47978e-5 0 0.0123233506" mass="0.691606304"
                diaginertia="3.86050e-4 5.16450e-3 4.83980e-3"/>
      <body name="Front_Weight" pos="0.30 0 0.08">
        <inertial pos="0 0 0" mass="0.252" diaginertia="1.3e-4 1.3e-4 2.55e-4"/>
      </body>
      <body name="Back_Weight" pos="-0.30 0 0.08">
        <inertial pos="0 0 0" mass="0.252" diaginertia="1.3e-4 1.3e-4 2.55e-4"/>
      </body>
      <body name="Thigh">
        <joint name="{hip}" type="hinge" axis="0 1 0"/>
        <inertial pos="-0.0026650866 0 -0.0184404554" mass="0.680521374"
                  diaginertia="1.21568e-3 1.56424e-3 4.04763e-4"/>
        <body name="Shank" pos="0 0 -0.22">
          <joint name="{knee}" type="hinge" axis="0 1 0"/>
          <inertial pos="0.0091715795 0 -0.1042827124" mass="0.061349377"
                    diaginertia="1.62590e-4 1.66902e-4 8.47093e-6"/>
          <body name="Foot" pos="0.019174 0 -0.21916">
            <inertial pos="-1.57588e-4 0 -8.93727e-4" mass="0.012296155"
                      diaginertia="2.77122e-6 2.76529e-6 2.95606e-6"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("names", [("Hip", "Knee"), ("j_a", "j_b")])  # by name, then by index
def test_from_model_matches_facts_and_mass_matrix(names):
    model = mujoco.MjModel.from_xml_string(MUPS_LIKE_MJCF.format(hip=names[0], knee=names[1]))
    params = SrbParams.from_model(model)
    assert params.mass == pytest.approx(1.9498, abs=1e-4)  # facts §1.2
    assert params.pitch_inertia == pytest.approx(0.059, abs=1e-3)
    assert params.com_offset == (0.0, 0.0) and params.dt == 0.02

    mass, inertia, offset = model_inertia_at_default_pose(model)
    np.testing.assert_allclose(offset, (-0.0082, 0.0140), atol=1e-4)
    # Independent check: the pitch-hinge entry of the joint-space mass matrix at the default
    # pose is the locked-body inertia about the hip, I_com + m |c − hip|².
    data = mujoco.MjData(model)
    data.qpos[3:5] = (0.9, -1.8)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)  # MuJoCo 4 signature (m, d, dst)
    assert full[2, 2] == pytest.approx(inertia + mass * (offset[0] ** 2 + offset[1] ** 2), rel=1e-9)

    with_offset = SrbParams.from_model(model, use_com_offset=True, contact_height=0.0)
    assert with_offset.com_offset == pytest.approx(offset) and with_offset.contact_height == 0.0
