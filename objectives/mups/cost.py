"""Per-step design cost of facts §5, written once for numpy (evaluate) and torch (surrogate).

    l_k = w_heat · h(E_heat,k) + w_mech · h(E_mech,k) + w_h (z_{k+1} − z_des)² + w_v (ẋ_{k+1} − v_des)²

with E_heat = ‖τ_m‖² R / K_t² · Δt, E_mech = max(τ_m · q̇_{k+1}, 0) · Δt and h = log1p (or identity).
τ_m is, by default, the original's "objective PD" torque: K_p 40, K_d 1, clipped at 35, no spring,
from q, q̇ at the start of step k and the action a_k ('surrogate_pd'); 'sim_motor' uses the
simulator's own motor torque averaged over the 4 physics steps instead.
"""
from __future__ import annotations

from dataclasses import dataclass

from objectives import validate
from objectives.mups import constants as C
from objectives.mups.actuation import pd_torque  # noqa: F401  (re-exported: the cost's PD)
from objectives.mups.arraymath import xp_for
from objectives.space import ConfigError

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
