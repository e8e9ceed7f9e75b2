"""SurGE's surrogate gradient for MUPS v2: one batched torch pass over a recorded rollout (facts §6).

Given a :class:`sim.Trajectory` recorded by the no-grad simulator path and the normalised designs
X (P, n), every control step k of every design is handled at once, as one (P, N) batch:

    d(x)     = the physical design (P, 4): active parameters x ⊙ nominal, the fixed ones filled in
    a_k      = ā_k + π(o_k, d) − stopgrad π(o_k, d)     the simulator's action ā_k, the policy's gradient
    τ_m,k    = PD(q_k, q̇_k, a_k; K_p, K_d)              the objective's PD (cost.kp, cost.kd), no spring
    s^srb    = SRB(s_k, τ_m,k, d)                        Kino-SRB one step from the detached simulator
                                                         state s_k (srb.srb_step), spring τ_s(q_k; d)
    z_k+1    = z^sim_k+1 + z^srb − stopgrad z^srb         state alignment (ẋ likewise, for the speed term)
    l_k      = cost.step_costs(τ_m,k, z_k+1, ẋ_k+1, q̇^sim_k+1)

The observations o_k, the states s_k, the contact flags and q̇_k+1 are constants (the simulator's).
So the forward value equals the true objective (``evaluate``) and no gradient crosses time steps:
∇𝓛 is a sum of one-step terms, which is why one batched forward and one backward call give it.

Steps that the simulator did not take are not summed: a fallen candidate counts steps 0..fail_step
(its landing) plus the constant fall penalty, a diverged one is the constant ``diverged_penalty``
with zero gradient; exactly the rule of ``MupsObjective.evaluation_from``.

Paths. The design enters twice, through two leaves that both hold X:
- ``policy``: the policy's design input (π(o_k, d)), which reaches the heat term through τ_m and
  the height/speed terms through τ_m inside the SRB;
- ``spring``: the spring torque τ_s(q_k; d) inside the SRB dynamics (the height/speed terms only);
  with mups_leg also the SRB's mass, pitch inertia and leg length L2 of the design (``MupsModel.srb_for``,
  :mod:`leg`), so this path is "the design in the SRB dynamics".
∂𝓛/∂x is the sum of the two leaves' gradients (chain rule), so the path split is free: one backward.
Per-term gradients (``detail=True``) need one backward per term with a non-zero weight.

Options (``objective.surrogate``):
- ``srb: model`` (default) — SrbParams.from_model of the simulator's MjModel: total mass 1.9498 kg
  and pitch inertia about the CoM at the default pose (≈ 0.059 kg·m²), the hip point kept as the
  SRB's reference point; ``original`` — the original code's 2.5 kg, 0.05 kg·m², hip as CoM.
- ``contact: sim`` (default) — the simulator's foot-contact flag at the start of step k (the one
  the policy saw, |F_z| > 1 N); ``srb`` — the SRB's own 8 mm rule on its foot point.
- ``cost.torque: sim_motor`` — the heat term's torque is then the simulator's substep-mean motor
  torque, a recorded constant. Its value is kept (state alignment again) and its gradient is that
  of the simulator's PD at the start of the step, PD(q_k, q̇_k, a_k; the simulator's gains), i.e.
  τ = τ̄_sim + PD − stopgrad PD. The SRB always uses the objective's PD, as the original.

``anchor`` (tests and diagnostics): with ``anchor=X₀`` every ``stopgrad`` above is replaced by the
same quantity evaluated at X₀ instead of at X, which makes the pass an ordinary function
F(X; X₀) of X with F(X₀; X₀) = the true objective and ∇F(X₀; X₀) = the surrogate gradient at X₀, so
a finite difference of F checks the autograd result exactly.
"""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import numpy as np
import torch
from numba.core.errors import NumbaError

from objectives.mups.formulas.cost import COST_TERMS, pd_torque, step_costs  # noqa: F401
from objectives.mups.formulas.spring import DEFAULT_SPRING, SpringParams
from objectives.mups.formulas.srb_step import SrbParams, SrbState, srb_step
from objectives.mups.surrogate_adjoint import adjoint_pass, supported
from objectives.mups.surrogate_pass_result import SurrogatePass
from objectives.mups.torch_threads import torch_single_thread
from objectives.mups.trajectory import Observation, Trajectory
from objectives.space import ConfigError

F64 = torch.float64
SRB_CHOICES = ("model", "original")
CONTACT_CHOICES = ("sim", "srb")
PATHS = ("spring", "policy")


@dataclass(frozen=True)
class SurrogateSettings:
    """``objective.surrogate`` in the config (see the module doc)."""

    srb: str = "model"  # model | original
    contact: str = "sim"  # sim | srb
    detail: bool = False  # per-term gradients in SurrogateResult.info (one extra backward per term)
    compiled: bool = True  # the compiled adjoint (surrogate_adjoint.py) where it applies; false: always torch

    def __post_init__(self):
        if self.srb not in SRB_CHOICES:
            raise ConfigError(f"objective.surrogate.srb: expected one of {list(SRB_CHOICES)}, got {self.srb!r}")
        if self.contact not in CONTACT_CHOICES:
            raise ConfigError(f"objective.surrogate.contact: expected one of {list(CONTACT_CHOICES)}, "
                              f"got {self.contact!r}")
        for name in ("detail", "compiled"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"objective.surrogate.{name}: expected true or false, got {getattr(self, name)!r}")


def srb_params_for(choice: str, model, spring: SpringParams = DEFAULT_SPRING) -> SrbParams:
    """The SRB constants of ``surrogate.srb``: the model's own mass/inertia, or the original's;
    the spring smoothing is always the simulator's, so both apply the same τ_s."""
    if choice == "original":
        return dataclasses.replace(SrbParams.original(), spring=spring)
    if choice == "model":
        return dataclasses.replace(SrbParams.from_model(model), spring=spring)
    raise ConfigError(f"objective.surrogate.srb: expected one of {list(SRB_CHOICES)}, got {choice!r}")


def _t(a: np.ndarray) -> torch.Tensor:
    # frozen failed candidates are finite already; nan_to_num only guards the masked-out steps
    return torch.from_numpy(np.nan_to_num(np.ascontiguousarray(a, dtype=float), nan=0.0, posinf=0.0, neginf=0.0))


@dataclass
class PassForward:
    """The forward half of :func:`surrogate_pass` (torch tensors of the graph from the two design leaves)."""

    values: torch.Tensor  # (P,) penalised surrogate value
    objective_sum: torch.Tensor  # (P,) the summed step costs (what the backward differentiates)
    totals: dict[str, torch.Tensor]  # per-term totals (P,)
    counted: torch.Tensor  # (P, N) bool: the steps the simulator took
    action_error: torch.Tensor  # (P, N, 2) |π(o_k, d) − ā_k|, detached: the action recomputation check
    srb_z: torch.Tensor  # (P, N) the SRB's one-step height, detached
    z_sim: torch.Tensor  # (P, N) the simulator's next height


def pass_forward(model, tr: Trajectory, x_pol: torch.Tensor, x_spr: torch.Tensor,
                 anchor: np.ndarray | None = None) -> PassForward:
    """The surrogate's forward pass (module doc) from the two leaves holding the designs: ``x_pol`` (the
    policy's design input) and ``x_spr`` (the design in the SRB dynamics), both (P, n) float64. Everything
    else is a constant of the recorded rollout ``tr``. :func:`surrogate_pass` makes the leaves and
    differentiates; a caller may hand in its own tensors (for example to trace the pass)."""
    cs = model.cost
    settings = model.surrogate
    counted = torch.from_numpy(tr.counted)

    # constants from the simulator (P, N, ...): observation / state at the start of each step
    obs = Observation(*(_t(getattr(tr, f)[:, :-1]) for f in ("base", "base_vel", "q", "qd", "contact",
                                                             "angmom", "com")))
    a_sim = _t(tr.action)
    z_sim, vx_sim, qd_next = _t(tr.base[:, 1:, 1]), _t(tr.base_vel[:, 1:, 0]), _t(tr.qd[:, 1:])
    state = SrbState(x=obs.base[..., 0], z=obs.base[..., 1], pitch=obs.base[..., 2], vx=obs.base_vel[..., 0],
                     vz=obs.base_vel[..., 1], pitch_rate=obs.base_vel[..., 2], q=obs.q, qd=obs.qd)
    contact = obs.contact if settings.contact == "sim" else None

    d_pol = model.physical(x_pol)[:, None, :]
    d_spr = model.physical(x_spr)[:, None, :]
    sim_gains = tuple(tr.kp_kd)

    def heat_torque(a, tau_objective_pd):
        if cs.torque == "sim_motor":  # recorded substep mean; gradient of the simulator's PD
            return pd_torque(obs.q, obs.qd, a, *sim_gains)
        return tau_objective_pd

    pi = model.policy.forward(obs, a_sim, d_pol)  # (P, N, 2), one call for all P×N steps
    if anchor is None:
        pi_ref = pi.detach()
    else:
        with torch.no_grad():
            d_anchor = model.physical(torch.as_tensor(np.asarray(anchor, dtype=float), dtype=F64))[:, None, :]
            pi_ref = model.policy.forward(obs, a_sim, d_anchor)
            tau_a = pd_torque(obs.q, obs.qd, a_sim, cs.kp, cs.kd)
            nxt_a, _ = srb_step(state, tau_a, d_anchor, model.srb_for(d_anchor), contact=contact)
            z_anchor, vx_anchor = nxt_a.z, nxt_a.vx
            heat_anchor = heat_torque(a_sim, tau_a)
    a = a_sim + (pi - pi_ref)  # the simulator's action, the policy's gradient
    tau = pd_torque(obs.q, obs.qd, a, cs.kp, cs.kd)
    nxt, _ = srb_step(state, tau, d_spr, model.srb_for(d_spr), contact=contact)
    tau_h = heat_torque(a, tau)
    if anchor is None:
        z_anchor, vx_anchor = nxt.z.detach(), nxt.vx.detach()
        heat_anchor = tau_h.detach()
    z = z_sim + (nxt.z - z_anchor)  # state alignment: the simulator's value, the SRB's gradient
    vx = vx_sim + (nxt.vx - vx_anchor)
    if cs.torque == "sim_motor":
        tau_h = _t(tr.tau_motor_sim) + (tau_h - heat_anchor)

    per_step = step_costs(tau_h, z, vx, qd_next, cs)
    zero = torch.zeros((), dtype=F64)
    totals = {k: torch.where(counted, v, zero).sum(dim=1) for k, v in per_step.items()}
    objective_sum = sum(totals.values())
    values = model.penalised(objective_sum, torch.from_numpy(model.fall_penalty(tr).astype(float)),
                             np.asarray(tr.diverged, bool))
    return PassForward(values=values, objective_sum=objective_sum, totals=totals, counted=counted,
                       action_error=(pi.detach() - a_sim).abs(), srb_z=nxt.z.detach(), z_sim=z_sim)


def surrogate_path(model) -> tuple[str, str | None]:
    """Which pass :func:`surrogate_pass` runs for ``model``'s SurGE/GD calls: ("adjoint", None) or
    ("torch", why) (:func:`surrogate_adjoint.supported`, and ``surrogate.detail``, which only the torch
    pass gives)."""
    reason = "objective.surrogate.detail is true" if model.surrogate.detail else supported(model)
    return ("torch", reason) if reason is not None else ("adjoint", None)


def surrogate_pass(model, tr: Trajectory, X: np.ndarray, *, detail: bool = False,
                   anchor: np.ndarray | None = None, backward: bool = True):
    """The surrogate of the P designs X (P, n) over their recorded rollout tr: one batched pass.

    ``model`` is the objective's :class:`model.MupsModel` (cost, policy, SRB and surrogate settings,
    design mapping, penalties); X is the checked (P, n) float array the rollout was made from.
    Returns a :class:`SurrogatePass`; with ``backward=False`` returns the (P,) value tensor instead
    (for finite differences of F(X; anchor), see the module doc). The compiled adjoint
    (:mod:`surrogate_adjoint`) computes it where :func:`surrogate_adjoint.supported` allows and neither
    ``detail`` nor ``anchor`` is asked for; :func:`torch_pass` everywhere else.
    """
    if X.shape[0] != tr.action.shape[0]:
        raise ValueError(f"surrogate_pass: {X.shape[0]} designs for a trajectory of {tr.action.shape[0]}")
    if backward and not detail and anchor is None and supported(model) is None:
        try:
            return adjoint_pass(model, tr, X)
        except NumbaError as exc:  # numba could not build it: one line, the torch pass still works
            plain = re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).strip()  # numba colours its messages
            first = (plain.splitlines() or [type(exc).__name__])[0]
            raise ConfigError(f"objective.surrogate.compiled: the compiled pass could not be built ({first}); "
                              f"objective.surrogate.compiled=false runs the torch pass") from None
    return torch_pass(model, tr, X, detail=detail, anchor=anchor, backward=backward)


@torch_single_thread()
@torch.enable_grad()  # also when a caller is inside torch.no_grad()
def torch_pass(model, tr: Trajectory, X: np.ndarray, *, detail: bool = False,
               anchor: np.ndarray | None = None, backward: bool = True):
    """:func:`surrogate_pass` as one batched torch forward and backward (module doc), for every setting."""
    P, N = tr.action.shape[:2]
    if X.shape[0] != P:
        raise ValueError(f"surrogate_pass: {X.shape[0]} designs for a trajectory of {P}")
    cs = model.cost
    # two leaves holding the same X: the policy's design input and the SRB's spring
    x_pol = torch.tensor(X, dtype=F64, requires_grad=backward)
    x_spr = torch.tensor(X, dtype=F64, requires_grad=backward)
    fw = pass_forward(model, tr, x_pol, x_spr, anchor)
    counted, totals, objective_sum, values = fw.counted, fw.totals, fw.objective_sum, fw.values
    if not backward:
        return values

    zero = torch.zeros((), dtype=F64)
    diagnostics = {}
    with torch.no_grad():
        mismatch = torch.where(counted[..., None], fw.action_error, zero)
        diagnostics["action_recompute_max_err"] = float(mismatch.max()) if mismatch.numel() else 0.0

    leaves = [x_pol, x_spr]
    n = X.shape[1]
    zeros = lambda: np.zeros((P, n))
    as_np = lambda g: zeros() if g is None else g.detach().numpy().copy()
    if not detail:
        g_pol, g_spr = torch.autograd.grad(objective_sum.sum(), leaves, allow_unused=True)  # the one backward
        paths = {"spring": as_np(g_spr), "policy": as_np(g_pol)}
        return SurrogatePass(values=values.detach().numpy().copy(), grads=paths["spring"] + paths["policy"],
                             grad_paths=paths, terms={k: v.detach().numpy().copy() for k, v in totals.items()},
                             diagnostics=diagnostics)

    active_terms = [k for k in totals if _weight(cs, k) != 0.0]
    grad_terms, term_paths = {}, {}
    for i, k in enumerate(active_terms):
        g_pol, g_spr = torch.autograd.grad(totals[k].sum(), leaves, allow_unused=True,
                                           retain_graph=i < len(active_terms) - 1)
        term_paths[f"{k}/policy"], term_paths[f"{k}/spring"] = as_np(g_pol), as_np(g_spr)
        grad_terms[k] = term_paths[f"{k}/policy"] + term_paths[f"{k}/spring"]
    paths = {p: sum((term_paths[f"{k}/{p}"] for k in active_terms), zeros()) for p in PATHS}
    with torch.no_grad():
        err = torch.where(counted, (fw.srb_z - fw.z_sim).abs(), zero).sum(1) / counted.sum(1).clamp(min=1)
        diagnostics["srb_z_abs_err_mean"] = float(err.mean())
    return SurrogatePass(values=values.detach().numpy().copy(), grads=paths["spring"] + paths["policy"],
                         grad_paths=paths, grad_terms=grad_terms, grad_term_paths=term_paths,
                         terms={k: v.detach().numpy().copy() for k, v in totals.items()}, diagnostics=diagnostics)


def _weight(cs, term: str) -> float:
    return {"heat": cs.w_heat, "mech": cs.w_mech, "height": cs.w_height, "speed": cs.w_speed}[term]
