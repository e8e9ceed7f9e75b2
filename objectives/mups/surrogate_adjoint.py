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

and, once per design, the latent → the privileged encoder → the normalised design → x. Clamps pass the
gradient where the value lies inside their bounds, both ends included (torch's ``clamp``); the ELU's
derivative is e^y = ELU(y) + 1 for y ≤ 0 and 1 above. The actor's hidden activations are the simulator's
own: the compiled rollout keeps them (``Trajectory.activations``), or :func:`_actor_forward` runs the
simulator's compiled step (:func:`compiled_kernels.learned_kernel`) on the recorded steps again, which gives
the same bits; ``action_recompute_max_err`` compares the actions they give with the recorded ones.

The result is not the torch pass's bit for bit (the sums run in another order; ``log1p`` is the C
library's, numpy's and torch's are their own): ``tests/test_surrogate_adjoint.py`` checks it against the
torch pass, value, both paths and the per-term totals, to 1e-11 relative on designs that stand, fall,
clip their actions and torques and diverge, and ``scripts/check_identical_records.py --rtol`` compares
whole SurGE runs (docs/objectives.md, "Surrogate gradient").

Scope: :func:`supported` names what it covers (the learned policy, ``surrogate.srb`` either, ``contact:
sim``, ``cost.torque: surrogate_pd``, no per-design SRB (mups_leg), the SRB's hip as its CoM, the GRF
unrotated: the defaults), and :func:`surrogate.surrogate_pass` runs the torch pass for everything else,
for ``detail`` and ``anchor``, and with ``objective.surrogate.compiled=false``.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from objectives.mups import constants as C
from objectives.mups.surrogate_pass_result import SurrogatePass

# slots of the scalar constants in the pass's ``consts`` array (module-level ints: numba's compile-time constants)
(KP, KD, Q0_HIP, Q0_KNEE, ACT_SCALE, ACT_CLIP, TAU_CLIP, SP_BETA, SP_THRESHOLD, MASS, DT_SRB, L_THIGH, L_SHANK,
 W_HEAT, W_MECH, W_HEIGHT, W_SPEED, Z_DES, V_DES, USE_LOG1P, HEAT_K, DT_COST, FALL_PER_STEP, DIVERGED_PENALTY,
 N_CONSTS) = range(25)
L1, L3, L5, L6 = C.L1_PARALLELOGRAM, C.THIGH_LENGTH, C.L5_SLIDER_OFFSET, C.L6_SLIDER_SHIFT
HALF_PI = np.pi / 2


def supported(model) -> str | None:
    """None where :func:`adjoint_pass` computes ``model``'s surrogate; else why not (the torch pass runs)."""
    s = model.srb
    if not model.surrogate.compiled:
        return "objective.surrogate.compiled is false"
    if model.morphology is not None:
        return "the SRB depends on the design (mups_leg)"
    if model.policy.actor_adjoint() is None:
        return f"the {model.policy.name!r} policy has no compiled adjoint"
    if model.surrogate.contact != "sim":
        return "surrogate.contact is not sim"
    if model.cost.torque != "surrogate_pd":
        return "cost.torque is not surrogate_pd"
    if tuple(s.com_offset) != (0.0, 0.0) or s.rotate_grf:
        return "the SRB has a CoM offset or a rotated GRF"
    if model.base_design.shape[0] != 4:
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
    """What the pass needs of a learned policy (:meth:`learned.policy.LearnedPolicy.actor_adjoint`).

    ``kernel``: the simulator's compiled actor step (:func:`compiled_kernels.learned_kernel`), ``width`` its aux
    row, ``hidden`` the aux offsets of its three hidden layers' activations, ``latent`` the latent's size;
    ``layers``: the body's hidden → hidden and output weights (float64, stored (out, in)) the backward multiplies by,
    ``first_latent`` the first layer's rows for the latent; ``encoder``: the privileged encoder's (w, b);
    ``out_bias``: the output layer's bias (the recomputed actions of the check); ``privileged``: the privileged
    vector of the all-zero design and ``design_columns`` the slots the normalised
    design fills (privileged = template + d/nominal there, checked when built); ``nominal``: the normalisation;
    ``clock(N)``: the (N, 2) clock rows of the N steps; ``latent_rows(design)``: the kernel's aux rows (P, width) of
    physical designs, their latents filled in (the simulator's own, :attr:`policy_api.CompiledKernel.aux`)."""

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
    recorded steps again, from the same inputs, so they are the same bits either way. Then :func:`_encode`
    (the encoder's activations) and :func:`_backward` (the rest), both cached on disk by numba."""
    ad = model.policy.actor_adjoint()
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
    _encode(ad.privileged, ad.design_columns, design, ad.nominal, e0, f0, e1, f1, h_e0, h_e1)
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


@njit(nogil=True, error_model="numpy", cache=True)
def _affine(x, w, b, out):
    """out = x @ w + b (the encoder's layers; w (in, out))."""
    for j in range(w.shape[1]):
        out[j] = b[j]
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            out[j] += x[i] * w[i, j]


@njit(nogil=True, error_model="numpy", cache=True)
def _elu_slope(h):
    """ELU'(y) from the activation h = ELU(y): 1 where h > 0, h + 1 = e^y where h ≤ 0."""
    return 1.0 if h > 0.0 else h + 1.0


@njit(nogil=True, error_model="numpy", cache=True, fastmath={"contract"})
def _back(wt, g_out, act, g_in):
    """g_in = (wtᵀ @ g_out) ⊙ ELU'(act): the gradient at a layer's input pre-activation, from the layer's
    weights stored (out, in) (torch's layout), so that the inner loop runs over independent inputs
    (vectorised; each input's sum in the order of the outputs, eight of them per pass over the inputs
    with fused multiply-adds, so g_in is loaded and stored once per eight outputs)."""
    n = wt.shape[1]
    for i in range(n):
        g_in[i] = 0.0
    j = 0
    while j + 8 <= wt.shape[0]:
        g0, g1, g2, g3 = g_out[j], g_out[j + 1], g_out[j + 2], g_out[j + 3]
        g4, g5, g6, g7 = g_out[j + 4], g_out[j + 5], g_out[j + 6], g_out[j + 7]
        r0, r1, r2, r3 = wt[j], wt[j + 1], wt[j + 2], wt[j + 3]
        r4, r5, r6, r7 = wt[j + 4], wt[j + 5], wt[j + 6], wt[j + 7]
        for i in range(n):
            acc = g_in[i] + r0[i] * g0
            acc = acc + r1[i] * g1
            acc = acc + r2[i] * g2
            acc = acc + r3[i] * g3
            acc = acc + r4[i] * g4
            acc = acc + r5[i] * g5
            acc = acc + r6[i] * g6
            g_in[i] = acc + r7[i] * g7
        j += 8
    while j < wt.shape[0]:
        gj, row = g_out[j], wt[j]
        for i in range(n):
            g_in[i] += row[i] * gj
        j += 1
    for i in range(n):
        g_in[i] *= _elu_slope(act[i])


@njit(nogil=True, error_model="numpy", cache=True)
def _spring(q_knee, ks, l0, l2, l4, beta, threshold, dtau):
    """τ_s of :func:`spring.spring_torque` (facts §3) and its partials ``dtau`` (4) in (k_s, l0, l2, l4)."""
    theta = -q_knee - HALF_PI
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    c = L1 + l4
    offset = L5 - c * cos_t
    root = math.sqrt(l2 * l2 - offset * offset)
    s = l0 - L3 + L6 + c * sin_t + root
    ds = c * cos_t - c * sin_t * offset / root
    s_mm = 1000.0 * s
    bz = beta * s_mm
    if bz > threshold:
        soft, slope = s_mm, 1.0
    else:
        e = math.exp(min(bz, threshold))
        soft, slope = math.log1p(e) / beta, e / (e + 1.0)
    delta = soft / 1000.0
    tau = ks * delta * ds
    d_s = ks * ds * slope  # ∂τ/∂s (δ'(s) = softplus' of s in mm)
    d_ds = ks * delta  # ∂τ/∂(ds/dθ)
    r3 = root * root * root
    dtau[0] = delta * ds
    dtau[1] = d_s
    dtau[2] = d_s * (l2 / root) + d_ds * (c * sin_t * offset * l2 / r3)
    dtau[3] = (d_s * (sin_t + offset * cos_t / root)
               + d_ds * (cos_t - sin_t * offset / root + c * sin_t * cos_t / root
                         + c * sin_t * offset * offset * cos_t / r3))
    return tau


@njit(nogil=True, error_model="numpy", cache=True)
def _clamp(x, lim):
    """(clamp(x, ±lim), 1.0 inside [−lim, lim] both ends included else 0.0): torch.clamp and its gradient."""
    if x < -lim:
        return -lim, 0.0
    if x > lim:
        return lim, 0.0
    return x, 1.0


@njit(nogil=True, error_model="numpy", cache=True)
def _encode(priv0, design_cols, design, nominal, e0, f0, e1, f1, h_e0, h_e1):
    """The privileged encoder's two ELU activations of each design (P, ·), for the backward: the privileged
    vector is the template ``priv0`` with the normalised design in its slots."""
    priv = priv0.copy()
    for p in range(design.shape[0]):
        for i in range(design_cols.shape[0]):
            priv[design_cols[i]] = design[p, i] / nominal[i]
        a0, a1 = h_e0[p], h_e1[p]
        _affine(priv, e0, f0, a0)
        for j in range(a0.shape[0]):
            a0[j] = max(a0[j], math.expm1(min(a0[j], 0.0)))
        _affine(a0, e1, f1, a1)
        for j in range(a1.shape[0]):
            a1[j] = max(a1[j], math.expm1(min(a1[j], 0.0)))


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
            ac0, m_a0 = _clamp(a0, k[ACT_CLIP])
            ac1, m_a1 = _clamp(a1, k[ACT_CLIP])
            tm0, m_u0 = _clamp(k[KP] * (k[Q0_HIP] + k[ACT_SCALE] * ac0 - q[p, t, 0]) - k[KD] * qd[p, t, 0], k[TAU_CLIP])
            tm1, m_u1 = _clamp(k[KP] * (k[Q0_KNEE] + k[ACT_SCALE] * ac1 - q[p, t, 1]) - k[KD] * qd[p, t, 1], k[TAU_CLIP])
            # spring and the SRB's torque clamp, leg Jacobian and GRF (srb.srb_step, grf_from_torque)
            ts = _spring(q[p, t, 1], ks, l0, l2, l4, k[SP_BETA], k[SP_THRESHOLD], dtau)
            t0, m_t0 = _clamp(tm0, k[TAU_CLIP])
            t1, m_t1 = _clamp(tm1 + ts, k[TAU_CLIP])
            q1, q12 = q[p, t, 0], q[p, t, 0] + q[p, t, 1]
            c1, c12, sn1, sn12 = math.cos(q1), math.cos(q12), math.sin(q1), math.sin(q12)
            ja = -k[L_THIGH] * c1 - k[L_SHANK] * c12
            jb = -k[L_SHANK] * c12
            jc = k[L_THIGH] * sn1 + k[L_SHANK] * sn12
            jd = k[L_SHANK] * sn12
            det = ja * jd - jb * jc
            # per-step costs (cost.step_costs) on the simulator's next state (state alignment)
            e_heat = (tm0 * tm0 + tm1 * tm1) * k[HEAT_K] * k[DT_COST]
            power = tm0 * qd[p, t + 1, 0] + tm1 * qd[p, t + 1, 1]
            e_mech = max(power, 0.0) * k[DT_COST]
            dz = base[p, t + 1, 1] - k[Z_DES]
            dv = base_vel[p, t + 1, 0] - k[V_DES]
            heat = k[W_HEAT] * (math.log1p(e_heat) if use_log1p else e_heat)
            mech = k[W_MECH] * (math.log1p(e_mech) if use_log1p else e_mech)
            height = k[W_HEIGHT] * dz * dz
            speed = k[W_SPEED] * dv * dv
            terms[p, 0] += heat
            terms[p, 1] += mech
            terms[p, 2] += height
            terms[p, 3] += speed
            # backward: z_{k+1}, ẋ_{k+1} → f → τ
            cflag = contact[p, t]
            g_fz = -(2.0 * k[W_HEIGHT] * dz * k[DT_SRB] * k[DT_SRB] / k[MASS]) * cflag  # f = −(fx', fz')
            g_fx = -(2.0 * k[W_SPEED] * dv * k[DT_SRB] / k[MASS]) * cflag
            g_t0 = (g_fx * jd - g_fz * jb) / det * m_t0
            g_t1 = (g_fz * ja - g_fx * jc) / det * m_t1
            for i in range(4):
                g_spr[p, i] += g_t1 * dtau[i]
            # τ_m also feeds the heat and mech terms
            g_e = k[W_HEAT] / (1.0 + e_heat) if use_log1p else k[W_HEAT]
            g_sq = g_e * k[DT_COST] * k[HEAT_K]
            g_m = 0.0
            if power >= 0.0:
                g_m = (k[W_MECH] / (1.0 + e_mech) if use_log1p else k[W_MECH]) * k[DT_COST]
            g_tm0 = g_t0 + 2.0 * g_sq * tm0 + g_m * qd[p, t + 1, 0]
            g_tm1 = g_t1 + 2.0 * g_sq * tm1 + g_m * qd[p, t + 1, 1]
            g_a0 = g_tm0 * m_u0 * k[KP] * k[ACT_SCALE] * m_a0
            g_a1 = g_tm1 * m_u1 * k[KP] * k[ACT_SCALE] * m_a1
            # the actor's layers, back to the first layer's pre-activation (summed over the steps)
            for i in range(n2):
                g3[i] = (w3[0, i] * g_a0 + w3[1, i] * g_a1) * _elu_slope(acts[p, t, o2 + i])
            _back(w2, g3, acts[p, t, o1:o1 + n1], g2)
            _back(w1, g2, acts[p, t, :n0], g1)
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
        _back(e2t, g_lat, h_e1[p], g_e1)
        _back(e1t, g_e1, h_e0[p], g_e0)
        for i in range(design_cols.shape[0]):
            c = design_cols[i]
            acc = 0.0
            for j in range(e0.shape[1]):
                acc += e0[c, j] * g_e0[j]
            g_pol[p, i] = acc / nominal[i]


from objectives.mups import numba_cache  # noqa: E402 - after the kernels it checks

numba_cache.drop_damaged(__name__)  # a damaged on-disk entry of this module's kernels is recompiled, not a crash
