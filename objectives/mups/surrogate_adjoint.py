"""SurGE's surrogate gradient in one compiled pass: the adjoint of :func:`surrogate.pass_forward`, by hand.

Why by hand. The torch pass (:mod:`surrogate`) is ≈ 1400 small aten ops for one design (P = 1, N = 100), so
it is per-op overhead, 1.6–2.7 ms, against a generation of ≈ 13 ms at 2 threads; SurGE/CMA-ES ≤ 1.15
(issue 20) leaves ≈ 0.26 ms for it. torch's own compilers do not get there (``scripts/pass_compilers.py``:
``torch.jit.trace`` 1.06 ms; ``torch.compile`` 1.3 ms after a 6–22 s compile; TorchScript's fuser needs the
LLVM the CPU wheel lacks), and numba, which runs the simulator's loop, has no automatic differentiation. The
pass has no gradient across time steps (state alignment, :mod:`surrogate`'s module doc), so its adjoint is
one short chain per counted control step k, written out here:

    l_k(τ_m, z_{k+1}, ẋ_{k+1})                      cost.step_costs (heat, mech, height, speed)
    z_{k+1}, ẋ_{k+1} of the SRB step                 srb.srb_step: ∂z/∂f_z = Δt²/m, ∂ẋ/∂f_x = Δt/m
    f = −c J⁻ᵀ τ                                     srb.grf_from_torque, c the simulator's contact flag
    τ = clamp(τ_m + (0, τ_s), ±35)                   srb.srb_step
      τ_s(q_knee; d)                                 spring.spring_torque: the *spring* path
      τ_m = PD(q, q̇, clip(a); K_p, K_d)              actuation.pd_torque
      a = ā + π(o_k, d) − stopgrad π(o_k, d)         the actor's three ELU layers: the *policy* path

and, once per design, the latent → the privileged encoder → the normalised design → x. Each link is its
formula's own compiled adjoint, beside the formula's array form in :mod:`objectives.mups.formulas`
(``spring.torque_adjoint``, ``actuation.pd_adjoint``/``pd_vjp``, ``srb_step.step_vjp``,
``cost.step_terms_adjoint``/``torque_vjp``, ``actor.back``/``encode``); :func:`_backward` strings them
together per step. Clamps pass the
gradient where the value lies inside their bounds, both ends included (torch's ``clamp``); the ELU's
derivative is e^y = ELU(y) + 1 for y ≤ 0 and 1 above. The actor's hidden activations are the simulator's
own: the compiled rollout keeps them (``Trajectory.activations``), or :func:`_actor_forward` runs the
simulator's compiled step (:func:`formulas.actor.learned_kernel`) on the recorded steps again, which gives
the same bits; ``action_recompute_max_err`` compares the actions they give with the recorded ones.

The result is not the torch pass's bit for bit (the sums run in another order; ``log1p`` is the C
library's, numpy's and torch's are their own): ``tests/test_surrogate_adjoint.py`` checks it against the
torch pass, value, both paths and the per-term totals, to 1e-11 relative on designs that stand, fall,
clip their actions and torques and diverge, and ``scripts/check_identical_records.py --rtol`` compares
whole SurGE runs (docs/engine_room.md, "Surrogate gradient").

Scope: :func:`supported` names what it covers (the learned policy, ``surrogate.srb`` either, ``contact:
sim``, ``cost.torque: surrogate_pd``, no per-design SRB (mups_leg), the SRB's hip as its CoM, the GRF
unrotated: the defaults), and :func:`surrogate.surrogate_pass` runs the torch pass for everything else,
for ``detail`` and ``anchor``, and with ``objective.surrogate.compiled=false``.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from objectives.mups import acceleration, numba_cache
from objectives.mups import constants as C
from objectives.mups.formulas import watch
from objectives.mups.formulas.actor import back, elu_slope, encode
from objectives.mups.formulas.actuation import pd_adjoint, pd_vjp
from objectives.mups.formulas.cost import step_terms_adjoint, torque_vjp
from objectives.mups.formulas.spring import torque_adjoint as spring_adjoint
from objectives.mups.formulas.srb_step import step_vjp as srb_vjp
from objectives.mups.surrogate_pass_result import SurrogatePass

watch(__file__)  # its cached kernels call the formulas' compiled adjoints (numba's cache: formulas/__init__.py)

# slots of the scalar constants in the pass's ``consts`` array (module-level ints: numba's compile-time constants)
(KP, KD, Q0_HIP, Q0_KNEE, ACT_SCALE, ACT_CLIP, TAU_CLIP, SP_BETA, SP_THRESHOLD, MASS, DT_SRB, L_THIGH, L_SHANK,
 W_HEAT, W_MECH, W_HEIGHT, W_SPEED, Z_DES, V_DES, USE_LOG1P, HEAT_K, DT_COST, FALL_PER_STEP, DIVERGED_PENALTY,
 N_CONSTS) = range(25)


def supported(model) -> str | None:
    """None where :func:`adjoint_pass` computes ``model``'s surrogate; else why not (the torch pass runs)."""
    s = model.srb
    if not model.surrogate.compiled:
        return "objective.surrogate.compiled is false"
    if model.morphology is not None:
        return "the SRB depends on the design (mups_leg)"
    if acceleration.actor_adjoint(model.policy) is None:
        return f"the {model.policy.name!r} policy has no compiled adjoint"
    if model.surrogate.contact != "sim":
        return "surrogate.contact is not sim"
    if model.cost.torque != "surrogate_pd":
        return "cost.torque is not surrogate_pd"
    if tuple(s.com_offset) != (0.0, 0.0) or s.rotate_grf:
        return "the SRB has a CoM offset or a rotated GRF"
    if model.base_design.shape[0] != len(C.PARAM_NAMES):
        return "the design is not the spring's four parameters"
    return None


_CONSTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # model -> its constants (a model is frozen)


def _consts(model) -> np.ndarray:
    """The pass's scalar constants (slots above) of ``model``: gains, clips, spring, SRB, cost, penalties;
    computed once per model (MupsModel is frozen)."""
    c = _CONSTS.get(model)
    if c is None:
        c = _CONSTS[model] = _constants_of(model)
        c.flags.writeable = False
    return c


def _constants_of(model) -> np.ndarray:
    cs, s = model.cost, model.srb
    c = np.zeros(N_CONSTS)
    c[[KP, KD]] = cs.kp, cs.kd
    c[[Q0_HIP, Q0_KNEE]] = C.Q0
    c[[ACT_SCALE, ACT_CLIP, TAU_CLIP]] = C.ACTION_SCALE, C.ACTION_CLIP, s.torque_clip
    c[[SP_BETA, SP_THRESHOLD]] = s.spring.softplus_beta, s.spring.softplus_threshold
    c[[MASS, DT_SRB, L_THIGH, L_SHANK]] = s.mass, s.dt, s.thigh_length, s.shank_length
    c[[W_HEAT, W_MECH, W_HEIGHT, W_SPEED, Z_DES, V_DES]] = cs.w_heat, cs.w_mech, cs.w_height, cs.w_speed, cs.z_des, cs.v_des
    c[[USE_LOG1P, HEAT_K, DT_COST]] = float(cs.use_log1p), cs.resistance / cs.torque_constant ** 2, cs.dt
    c[[FALL_PER_STEP, DIVERGED_PENALTY]] = model.fall_penalty_per_step, model.diverged_penalty
    return c


@dataclass(frozen=True)
class ActorAdjoint:
    """What the pass needs of a learned policy (:func:`acceleration.actor_adjoint`; the learned policy's is
    :func:`learned.acceleration.actor_adjoint`).

    ``kernel``: the simulator's compiled actor step (:func:`formulas.actor.learned_kernel`), ``width`` its aux
    row, ``hidden`` the aux offsets of its three hidden layers' activations, ``latent`` the latent's size;
    ``layers``: the body's hidden → hidden and output weights (float64, stored (out, in)) the backward multiplies by,
    ``first_latent`` the first layer's rows for the latent; ``encoder``: the privileged encoder's (w, b);
    ``out_bias``: the output layer's bias (the recomputed actions of the check); ``privileged``: the privileged
    vector of the all-zero design and ``design_columns`` the slots the normalised
    design fills (privileged = template + d/nominal there, checked when built); ``nominal``: the normalisation;
    ``clock(N)``: the (N, 2) clock rows of the N steps; ``latent_rows(design)``: the kernel's aux rows (P, width) of
    physical designs, their latents filled in (the simulator's own, :attr:`acceleration.CompiledKernel.aux`)."""

    kernel: object
    width: int
    hidden: tuple[int, int, int]
    latent: int
    layers: tuple
    first_latent: np.ndarray
    out_bias: np.ndarray
    encoder: tuple
    privileged: np.ndarray
    design_columns: np.ndarray
    nominal: np.ndarray
    clock: object
    latent_rows: object


def adjoint_pass(model, tr, X: np.ndarray):
    """The surrogate of the P designs X (P, n) over their recorded rollout ``tr``, as
    :func:`surrogate.surrogate_pass` returns it without ``detail`` (a :class:`surrogate_pass_result.SurrogatePass`).

    The actor's hidden activations at every recorded step are those the compiled rollout kept
    (``Trajectory.activations``, ``MupsObjective.surrogate_batch_detailed`` asks for them); without them (the
    Python loop, a trajectory from elsewhere) :func:`_actor_forward` runs the simulator's kernel on the
    recorded steps again, from the same inputs, so they are the same bits either way. Then :func:`actor.encode`
    (the encoder's activations) and :func:`_backward` (the rest), both cached on disk by numba."""
    ad = acceleration.actor_adjoint(model.policy)
    P, N = tr.action.shape[:2]
    design = model.physical(X)
    w1, w2, w3 = ad.layers
    (e0, f0), (e1, f1), (e2, f2) = ad.encoder
    s0, s1, s2 = ad.hidden
    n_hidden = s2 + w3.shape[1] - s0  # the three hidden layers' activations, one block of the aux row
    acts = tr.activations
    if acts is None or acts.shape != (P, N, n_hidden):
        acts = np.zeros((P, N, n_hidden))
        _actor_forward(ad.kernel, tr.base, tr.base_vel, tr.q, tr.qd, tr.action, tr.fail_step, tr.diverged, design,
                       ad.latent_rows(design), np.array(ad.clock(N)), s0, acts)
    h_e0, h_e1 = np.empty((P, e0.shape[1])), np.empty((P, e1.shape[1]))
    encode(ad.privileged, ad.design_columns, design, ad.nominal, e0, f0, e1, f1, h_e0, h_e1)
    out = np.empty((P, 14))  # one buffer: values, terms (4), the two paths (4 + 4), the action check
    values, terms, g_pol, g_spr, err = out[:, 0], out[:, 1:5], out[:, 5:9], out[:, 9:13], out[:1, 13]
    err[0] = 0.0
    _backward(tr.base, tr.base_vel, tr.q, tr.qd, tr.contact, tr.action, tr.fell, tr.diverged, tr.fail_step, design,
              acts, s1 - s0, s2 - s0, w1, w2, w3, ad.out_bias, ad.first_latent, e0, e1, e2, h_e0, h_e1,
              ad.design_columns, ad.nominal, _consts(model), values, terms, g_pol, g_spr, err)
    active = list(model.active)
    paths = {"spring": g_spr[:, active] * model.nominal, "policy": g_pol[:, active] * model.nominal}
    return SurrogatePass(values=values, grads=paths["spring"] + paths["policy"], grad_paths=paths,
                         terms={k: terms[:, i].copy() for i, k in enumerate(("heat", "mech", "height", "speed"))},
                         diagnostics={"action_recompute_max_err": float(err[0])})


@njit(nogil=True, error_model="numpy", cache=True)
def _counted_last(fail_step, N):
    """The last counted step of a design that did not diverge: its fall's step, else N − 1 (Trajectory.counted)."""
    return fail_step if fail_step >= 0 else N - 1


@njit(nogil=True, error_model="numpy")
def _actor_forward(kernel, base, base_vel, q, qd, action, fail_step, diverged, design, aux, clock, s0, acts):
    """The simulator's actor step (``kernel``) on every counted recorded step, from the rollout's own inputs
    (state, design, latent rows ``aux``, clock, last applied action): the hidden activations (offset ``s0``
    of the aux row) into ``acts`` (P, N, n). Not cached: ``kernel`` is a closure over one checkpoint's weights."""
    P, N, n = acts.shape
    qpos, qvel, extras, last, pi = np.zeros(5), np.zeros(5), np.zeros(4), np.zeros(2), np.zeros(2)
    for p in range(P):
        if diverged[p]:
            continue
        row = aux[p]
        for t in range(_counted_last(fail_step[p], N) + 1):
            for i in range(3):
                qpos[i], qvel[i] = base[p, t, i], base_vel[p, t, i]
            for i in range(2):
                qpos[3 + i], qvel[3 + i] = q[p, t, i], qd[p, t, i]
                last[i] = action[p, t - 1, i] if t > 0 else 0.0
            kernel(qpos, qvel, extras, design[p], row, clock[t], last, pi)
            for j in range(n):
                acts[p, t, j] = row[s0 + j]


@njit(nogil=True, error_model="numpy", cache=True)
def _backward(base, base_vel, q, qd, contact, action, fell, diverged, fail_step, design, acts, o1, o2, w1, w2, w3,
              b3, first_latent, e0, e1, e2, h_e0, h_e1, design_cols, nominal, k, values, terms, g_pol, g_spr, err):
    """The forward values, per-term totals and the two paths' gradients in the physical design of every design
    (module doc), in place; ``acts`` holds the actor's hidden activations per step (``o1``, ``o2``: the
    offsets of the second and third layers' in a row). ``err``: the largest |π(o_k, d) − ā_k| over the
    counted steps, π from the last hidden layer and the output layer (w3, b3): the recomputation check."""
    P, N = action.shape[0], action.shape[1]
    n0, n1, n2 = w1.shape[1], w2.shape[1], w3.shape[1]
    dtau = np.zeros(4)
    g3, g2, g1, acc1 = np.zeros(n2), np.zeros(n1), np.zeros(n0), np.zeros(n0)
    g_e1, g_e0, g_lat = np.zeros(e1.shape[1]), np.zeros(e0.shape[1]), np.zeros(e2.shape[1])
    e2t, e1t = e2.T.copy(), e1.T.copy()
    use_log1p = k[USE_LOG1P] != 0.0
    for p in range(P):
        for i in range(4):
            g_pol[p, i] = 0.0
            g_spr[p, i] = 0.0
            terms[p, i] = 0.0
        if diverged[p]:
            values[p] = k[DIVERGED_PENALTY]
            continue
        ks, l0, l2, l4 = design[p, 0], design[p, 1], design[p, 2], design[p, 3]
        for j in range(n0):
            acc1[j] = 0.0
        for t in range(_counted_last(fail_step[p], N) + 1):
            a0, a1 = action[p, t, 0], action[p, t, 1]
            for j in range(2):
                pj = b3[j]
                for i in range(n2):
                    pj += w3[j, i] * acts[p, t, o2 + i]
                err[0] = max(err[0], abs(pj - action[p, t, j]))
            # PD of the cost and the SRB (actuation.pd_torque)
            tm0, m_u0, m_a0 = pd_adjoint(a0, k[Q0_HIP], q[p, t, 0], qd[p, t, 0], k[KP], k[KD], k[ACT_SCALE], k[ACT_CLIP],
                                         k[TAU_CLIP])
            tm1, m_u1, m_a1 = pd_adjoint(a1, k[Q0_KNEE], q[p, t, 1], qd[p, t, 1], k[KP], k[KD], k[ACT_SCALE],
                                         k[ACT_CLIP], k[TAU_CLIP])
            # the spring inside the SRB (spring.spring_torque)
            ts = spring_adjoint(q[p, t, 1], ks, l0, l2, l4, k[SP_BETA], k[SP_THRESHOLD], dtau)
            # per-step costs (cost.step_costs) on the simulator's next state (state alignment)
            heat, mech, height, speed, g_sq, g_m, g_z, g_vx = step_terms_adjoint(
                tm0, tm1, qd[p, t + 1, 0], qd[p, t + 1, 1], base[p, t + 1, 1], base_vel[p, t + 1, 0], k[W_HEAT],
                k[W_MECH], k[W_HEIGHT], k[W_SPEED], k[Z_DES], k[V_DES], use_log1p, k[HEAT_K], k[DT_COST])
            terms[p, 0] += heat
            terms[p, 1] += mech
            terms[p, 2] += height
            terms[p, 3] += speed
            # backward: z_{k+1}, ẋ_{k+1} → f → τ (the SRB step, the spring inside it)
            g_t0, g_t1 = srb_vjp(g_z, g_vx, tm0, tm1 + ts, q[p, t, 0], q[p, t, 1], contact[p, t], k[L_THIGH],
                                 k[L_SHANK], k[MASS], k[DT_SRB], k[TAU_CLIP])
            for i in range(4):
                g_spr[p, i] += g_t1 * dtau[i]
            # τ_m also feeds the heat and mech terms
            g_tm0 = torque_vjp(g_t0, tm0, qd[p, t + 1, 0], g_sq, g_m)
            g_tm1 = torque_vjp(g_t1, tm1, qd[p, t + 1, 1], g_sq, g_m)
            g_a0 = pd_vjp(g_tm0, m_u0, m_a0, k[KP], k[ACT_SCALE])
            g_a1 = pd_vjp(g_tm1, m_u1, m_a1, k[KP], k[ACT_SCALE])
            # the actor's layers, back to the first layer's pre-activation (summed over the steps)
            for i in range(n2):
                g3[i] = (w3[0, i] * g_a0 + w3[1, i] * g_a1) * elu_slope(acts[p, t, o2 + i])
            back(w2, g3, acts[p, t, o1:o1 + n1], g2)
            back(w1, g2, acts[p, t, :n0], g1)
            for j in range(n0):
                acc1[j] += g1[j]
        lost = N - 1 - fail_step[p] if fell[p] else 0
        values[p] = terms[p, 0] + terms[p, 1] + terms[p, 2] + terms[p, 3] + k[FALL_PER_STEP] * lost
        # the latent → the encoder → the normalised design → the physical design
        for i in range(g_lat.shape[0]):
            acc = 0.0
            for j in range(n0):
                acc += first_latent[i, j] * acc1[j]
            g_lat[i] = acc
        back(e2t, g_lat, h_e1[p], g_e1)
        back(e1t, g_e1, h_e0[p], g_e0)
        for i in range(design_cols.shape[0]):
            c = design_cols[i]
            acc = 0.0
            for j in range(e0.shape[1]):
                acc += e0[c, j] * g_e0[j]
            g_pol[p, i] = acc / nominal[i]


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
