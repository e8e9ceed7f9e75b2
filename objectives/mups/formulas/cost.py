"""Per-step design cost of facts §5, in its three forms.

    l_k = w_heat · h(E_heat,k) + w_mech · h(E_mech,k) + w_h (z_{k+1} − z_des)² + w_v (ẋ_{k+1} − v_des)²

with E_heat = ‖τ_m‖² R / K_t² · Δt, E_mech = max(τ_m · q̇_{k+1}, 0) · Δt and h = log1p (or identity).
τ_m is, by default, the original's "objective PD" torque: K_p 40, K_d 1, clipped at 35, no spring,
from q, q̇ at the start of step k and the action a_k ('surrogate_pd'); 'sim_motor' uses the
simulator's own motor torque averaged over the 4 physics steps instead.

Forms, all written by hand (numba compiles neither :mod:`arraymath`'s namespace nor torch and has no
automatic differentiation):
- :func:`step_costs`: the array form, numpy (``evaluate``) and torch (the surrogate pass);
- :func:`step_terms`: the scalar compiled forward of one step, the same operations in the same order;
- :func:`step_terms_adjoint`: the compiled adjoint (the compiled surrogate pass): the four terms and
  their partials in τ_m (through :func:`torque_vjp`), z_{k+1} and ẋ_{k+1}; log1p passes 1/(1 + e), the
  max(·, 0) of E_mech passes where its argument is ≥ 0 (torch's ``clamp_min``/``maximum`` at the tie).
``tests/test_formulas.py`` checks the forward bit for bit and the partials against torch autograd.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from objectives import validate
from objectives.mups import constants as C
from objectives.mups import numba_cache
from objectives.mups.arraymath import xp_for
from objectives.mups.formulas import watch
from objectives.mups.formulas.actuation import pd_torque  # noqa: F401  (re-exported: the cost's PD)
from objectives.space import ConfigError

watch(__file__)
JIT = dict(nogil=True, error_model="numpy", cache=True)

TORQUE_CHOICES = ("surrogate_pd", "sim_motor")
COST_TERMS = ("heat", "mech", "height", "speed")  # the per-step terms of step_costs, in order


@dataclass(frozen=True)
class CostSettings:
    w_heat: float = 1.0
    w_mech: float = 0.0
    w_height: float = 5.0
    w_speed: float = 0.0
    z_des: float = 0.5  # m, target hip height
    v_des: float = 0.0  # m/s, target forward speed
    use_log1p: bool = True
    torque: str = "surrogate_pd"  # one of TORQUE_CHOICES
    kp: float = C.GAINS_OBJECTIVE[0]  # gains of the 'surrogate_pd' torque
    kd: float = C.GAINS_OBJECTIVE[1]
    resistance: float = C.MOTOR_R
    torque_constant: float = C.MOTOR_KT
    dt: float = C.CONTROL_DT

    def __post_init__(self):
        if self.torque not in TORQUE_CHOICES:
            raise ConfigError(f"objective.cost.torque: expected one of {list(TORQUE_CHOICES)}, got {self.torque!r}")
        validate.fields(self, "objective.cost", ("z_des", "v_des"), ("w_heat", "w_mech", "w_height", "w_speed", "kp", "kd"), ("resistance", "torque_constant", "dt"))


def step_costs(tau_m, z_next, vx_next, qd_next, settings: CostSettings = CostSettings()) -> dict:
    """Weighted per-step terms, each (..., N): 'heat', 'mech', 'height', 'speed'.

    tau_m (..., N, 2) is the motor torque of step k; the other inputs are the state after it."""
    s = settings
    xp = xp_for(tau_m, z_next)
    squash = xp.log1p if s.use_log1p else (lambda e: e)
    e_heat = (tau_m * tau_m).sum(-1) * (s.resistance / s.torque_constant ** 2) * s.dt
    e_mech = xp.maximum((tau_m * qd_next).sum(-1), 0.0) * s.dt
    dz = z_next - s.z_des
    dv = vx_next - s.v_des
    return {
        "heat": s.w_heat * squash(e_heat),
        "mech": s.w_mech * squash(e_mech),
        "height": s.w_height * dz * dz,
        "speed": s.w_speed * dv * dv,
    }


@njit(**JIT)
def step_terms(tm0, tm1, qd0, qd1, z, vx, w_heat, w_mech, w_height, w_speed, z_des, v_des, use_log1p, heat_k, dt):
    """(heat, mech, height, speed) of one step: :func:`step_costs` with motor torque (tm0, tm1), the next
    joint rates (qd0, qd1), height z and speed vx; ``heat_k`` = R / K_t², ``dt`` the control step."""
    e_heat = (tm0 * tm0 + tm1 * tm1) * heat_k * dt
    e_mech = max(tm0 * qd0 + tm1 * qd1, 0.0) * dt
    dz = z - z_des
    dv = vx - v_des
    heat = w_heat * (math.log1p(e_heat) if use_log1p else e_heat)
    mech = w_mech * (math.log1p(e_mech) if use_log1p else e_mech)
    return heat, mech, w_height * dz * dz, w_speed * dv * dv


@njit(**JIT)
def step_terms_adjoint(tm0, tm1, qd0, qd1, z, vx, w_heat, w_mech, w_height, w_speed, z_des, v_des, use_log1p,
                       heat_k, dt):
    """:func:`step_terms` and what its partials need: (heat, mech, height, speed, g_sq, g_m, ∂l/∂z, ∂l/∂ẋ),
    ∂l/∂τ_m,i = 2 g_sq τ_m,i + g_m q̇_i (:func:`torque_vjp`)."""
    e_heat = (tm0 * tm0 + tm1 * tm1) * heat_k * dt
    power = tm0 * qd0 + tm1 * qd1
    e_mech = max(power, 0.0) * dt
    dz = z - z_des
    dv = vx - v_des
    heat = w_heat * (math.log1p(e_heat) if use_log1p else e_heat)
    mech = w_mech * (math.log1p(e_mech) if use_log1p else e_mech)
    g_e = w_heat / (1.0 + e_heat) if use_log1p else w_heat
    g_sq = g_e * dt * heat_k
    g_m = 0.0
    if power >= 0.0:
        g_m = (w_mech / (1.0 + e_mech) if use_log1p else w_mech) * dt
    return heat, mech, w_height * dz * dz, w_speed * dv * dv, g_sq, g_m, 2.0 * w_height * dz, 2.0 * w_speed * dv


@njit(**JIT)
def torque_vjp(g, tm, qd_next, g_sq, g_m):
    """g + ∂l/∂τ_m of one joint (the heat and mech terms' share, :func:`step_terms_adjoint`), added to the
    gradient ``g`` that reaches τ_m through the SRB."""
    return g + 2.0 * g_sq * tm + g_m * qd_next


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
