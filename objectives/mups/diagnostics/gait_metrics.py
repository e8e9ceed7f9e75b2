"""How a MUPS policy hops and how much the design shapes its gait, measured the same way for every
policy (definitions: docs/policies.md, "Measuring how much the design shapes the gait"; the bars:
``mups_tools.policy_bars``).

- :func:`hop_metrics`: per design, touchdowns, apex over hops 2+, stance and flight time and the
  lift-off height and knee angle over hops 2+, final distance from the commanded path (|x| at
  v_des = 0), mean forward speed (read the apex against
  :mod:`objectives.mups.diagnostics.apex_budget`);
- :func:`one_step_leakage`: from the same state, the spread over designs of the next-step v_z and knee
  speed, relative to a counterfactual in which the policy is fed one fixed (nominal) design while the
  physical spring still varies — 0: the policy cancels the design's effect; ≈ 1: it does not adapt. Its
  spread: a bootstrap over the sampled states (the 5–95 % interval of the pooled ratio) and the
  quartiles of the per-state ratios; 8 states were too few (a 40-state sample moved the flight leakage
  of the learned policy from 1.63 / 1.13 to ≈ 0.5 / 0.8), so the default is 40 per phase;
- :func:`spring_correlation`: Spearman ρ of stance time and apex against τ_s(q_knee = −1.9; d)
  (``scipy.stats.spearmanr``) over a Latin hypercube of designs (``scipy.stats.qmc``), with its paired
  bootstrap 5–95 % interval (``scipy.stats.bootstrap``). The apex is taken above each design's standing
  hip height: the hop, not the leg. Where the morphology is fixed that is the hip apex less a constant
  (the same ρ); with mups_leg's shank length the standing height moves by ±4 cm, and the hip apex's
  ρ with the spring mostly measured the leg (Spearman of the hip apex with l_shank +0.89 over the 48
  report designs, of the hop's +0.15). Stances, flights and lift-offs are the crossings of
  :func:`foot_clearance`, which follows each design's shank and foot (the hardware's equal-link
  formula was up to 3 cm off for mups_leg and lost the stances of 20 of the 48 report designs);
- :func:`roughness`: the fraction of neighbouring cells of a 2-D grid whose objective differs by more than
  a threshold; :func:`local_noise`: std of f(x + σ ε), ε ~ N(0, I), at a design.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

from objectives.mups import constants as C
from objectives.mups.formulas.actuation import clip_action
from objectives.mups.formulas.spring import spring_torque
from objectives.mups.leg import shank_and_foot
from objectives.mups.parameters import ParameterSet
from objectives.mups.policy import leg_length
from objectives.mups.trajectory import Observation, Trajectory

NAMED_DESIGNS = {  # physical (k_s, l_0, l_r, l_c): docs/policies.md, "Design set"
    "nominal": (4115.0, 0.138, 0.10, 0.02), "start_4d": (8000.0, 0.11, 0.13, 0.02),
    "g1": (8000.0, 0.100, 0.10, 0.02), "g5": (7180.0, 0.130, 0.10, 0.02), "g20": (5570.0, 0.135, 0.10, 0.02),
}
SPRING_PROBE_KNEE = -1.9  # rad


def latin_hypercube(n: int, seed: int = 0, lower=C.BOUNDS_LOWER, upper=C.BOUNDS_UPPER) -> np.ndarray:
    """n normalised designs from a seeded Latin hypercube over a box (default: the 4-D box of facts §4)."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    u = stats.qmc.LatinHypercube(d=lower.size, seed=seed).random(n)
    return lower + u * (upper - lower)


def _segments(flag: np.ndarray, value: int) -> list[tuple[int, int]]:
    """[start, end) index ranges where flag == value."""
    out, start = [], None
    for k, f in enumerate(flag):
        if f == value and start is None:
            start = k
        elif f != value and start is not None:
            out.append((start, k))
            start = None
    if start is not None:
        out.append((start, len(flag)))
    return out


def foot_clearance(tr: Trajectory) -> np.ndarray:
    """(P, N+1) height of the foot's lowest point above the ground (m; negative: penetration), from
    the recorded pose and each design's leg: the foot centre sits at −ℓ(q_knee)(sin ψ, cos ψ) from the
    hip for equal links (ψ the leg angle; the hardware's thigh and shank are both 0.22 m), and a
    mups_leg shank of another length l_shank adds (l_shank − 0.22 m) along the knee → foot-centre
    direction θ₂ = pitch + q_hip + q_knee + the foot's offset angle; less the design's foot radius.
    (The equal-link leg is the hardware's formula to the bit: its shank term is not added.)"""
    pitch, q1, q2 = tr.base[:, :, 2], tr.q[:, :, 0], tr.q[:, :, 1]
    ell, _ = leg_length(q2, np)
    psi = pitch + q1 + 0.5 * (q2 + C.FOOT_OFFSET_ANGLE)
    foot_z = tr.base[:, :, 1] - ell * np.cos(psi)
    l_shank, r_foot = shank_and_foot(np.asarray(tr.design)[:, ParameterSet.morphology])
    extra = l_shank - C.SHANK_FOOT_LENGTH
    if np.any(extra != 0.0):
        foot_z = foot_z - extra[:, None] * np.cos(pitch + q1 + q2 + C.FOOT_OFFSET_ANGLE)
    return foot_z - r_foot[:, None]


def _crossings(h: np.ndarray) -> tuple[list[float], list[float]]:
    """Touchdown and lift-off times (in control steps, linearly interpolated) where h crosses 0."""
    down, up = [], []
    for k in range(len(h) - 1):
        a, b = h[k], h[k + 1]
        if a > 0 >= b:
            down.append(k + a / (a - b))
        elif a <= 0 < b:
            up.append(k + a / (a - b))
    return down, up


def _next_after(starts: list[float], ends: list[float]) -> list[tuple[float, float]]:
    """(start, the first end after it) for every start that has one: the completed phases."""
    pairs = []
    for t in starts:
        later = [u for u in ends if u > t]
        if later:
            pairs.append((t, later[0]))
    return pairs


def _design_crossings(tr: Trajectory) -> list[tuple[list[float], list[float]]]:
    """Per design, its touchdown and lift-off times (:func:`_crossings`) over its real states."""
    h = foot_clearance(tr)
    return [_crossings(h[i, :tr.last_real[i] + 1]) for i in range(h.shape[0])]


def _phases(tr: Trajectory, stance: bool) -> list[list[tuple[float, float]]]:
    """Per design, its completed stances (touchdown → lift-off; ``stance``) or flights (lift-off →
    touchdown) as (start, end) in control steps, between interpolated foot-clearance crossings of
    its real states."""
    return [_next_after(down, up) if stance else _next_after(up, down) for down, up in _design_crossings(tr)]


def stance_times(tr: Trajectory) -> list[np.ndarray]:
    """Per design, the durations (s) of completed stances between interpolated foot-clearance
    crossings (touchdown → lift-off), the initial settling included as the first."""
    return [np.array([(b - a) * C.CONTROL_DT for a, b in p]) for p in _phases(tr, stance=True)]


def flight_times(tr: Trajectory) -> list[np.ndarray]:
    """Per design, the durations (s) of completed flights (lift-off → touchdown, interpolated
    foot-clearance crossings)."""
    return [np.array([(b - a) * C.CONTROL_DT for a, b in p]) for p in _phases(tr, stance=False)]


def _lerp(v: np.ndarray, t: float) -> float:
    """v at fractional control step t (linear between the recorded steps)."""
    k = int(t)
    w = t - k
    return (1.0 - w) * v[k] + w * v[min(k + 1, len(v) - 1)]


def liftoff_states(tr: Trajectory) -> list[np.ndarray]:
    """Per design, (n, 2) hip height (m) and knee angle (rad) at each lift-off (linearly interpolated
    between the control steps around the foot-clearance crossing)."""
    out = []
    for i, (_, up) in enumerate(_design_crossings(tr)):
        rows = [(_lerp(tr.base[i, :, 1], t), _lerp(tr.q[i, :, 1], t)) for t in up]
        out.append(np.array(rows).reshape(-1, 2))
    return out


def flight_apexes(tr: Trajectory) -> list[np.ndarray]:
    """Per design, (n, 2) flight time (s) and apex (highest recorded hip height in it, m) of each
    completed flight (lift-off → touchdown, interpolated foot-clearance crossings)."""
    out = []
    for i, flights in enumerate(_phases(tr, stance=False)):
        rows = []
        for a, b in flights:
            z = tr.base[i, int(np.ceil(a)):int(np.floor(b)) + 1, 1]
            if z.size:
                rows.append(((b - a) * C.CONTROL_DT, z.max()))
        out.append(np.array(rows).reshape(-1, 2))
    return out


def survivor_hops(tr: Trajectory) -> np.ndarray:
    """(n, 2) flight time (s) and apex (m) of every completed flight of the designs that did not fail
    (:func:`flight_apexes`), all designs together: what ``apex_budget.hops_against_budget`` reads."""
    hops = [rows for rows, failed in zip(flight_apexes(tr), tr.failed) if not failed and rows.size]
    return np.concatenate(hops) if hops else np.zeros((0, 2))


def hop_metrics(tr: Trajectory, v_des: float = 0.0) -> dict[str, np.ndarray]:
    """(P,) arrays: touchdowns in the rollout, median apex (hip height, m) over hops 2+, median
    stance time (s, interpolated foot-clearance crossings) over stances 2+, median flight time (s)
    and hip height / knee angle at lift-off over flights 2+ (NaN without one), the final distance
    from the commanded path x = v_des·t (m; final |x| at the co-design task's v_des = 0), the mean
    forward speed x / t over the real states (m/s), and the failure flag. Only real states count."""
    P = tr.design.shape[0]
    out = {k: np.full(P, np.nan) for k in ("touchdowns", "apex", "stance_time", "flight_time", "liftoff_height",
                                           "liftoff_knee", "final_abs_x", "mean_speed")}
    last = tr.last_real
    for i in range(P):
        c = tr.contact[i, :last[i] + 1] > 0.5
        z = tr.base[i, :last[i] + 1, 1]
        out["touchdowns"][i] = int((np.diff(c.astype(int)) > 0).sum())
        flights = [(a, b) for a, b in _segments(c, 0) if a > 0]  # flights after a stance (not the initial drop)
        apexes = [z[a:b].max() for a, b in flights[1:] if b < len(c)]
        if apexes:
            out["apex"][i] = float(np.median(apexes))
        x, t = tr.base[i, last[i], 0], last[i] * C.CONTROL_DT
        out["final_abs_x"][i] = abs(x - v_des * t)
        out["mean_speed"][i] = x / t if t > 0 else np.nan
    _median_after_first(stance_times(tr), out["stance_time"])
    _median_after_first(flight_times(tr), out["flight_time"])
    lift = np.full((P, 2), np.nan)
    _median_after_first(liftoff_states(tr), lift)
    out["liftoff_height"], out["liftoff_knee"] = lift[:, 0].copy(), lift[:, 1].copy()
    out["failed"] = tr.failed.copy()
    return out


def _median_after_first(per_design: list[np.ndarray], out: np.ndarray) -> None:
    """out[i] = the median over design i's phases 2+ (rows of its array; the first phase is the initial
    settling), left as it is for a design with fewer than two."""
    for i, values in enumerate(per_design):
        if values.shape[0] > 1:
            out[i] = np.median(values[1:], axis=0)


def spring_probe(design_physical: np.ndarray) -> np.ndarray:
    """τ_s(q_knee = −1.9; d) for physical designs (P, 4)."""
    return spring_torque(np.full(design_physical.shape[0], SPRING_PROBE_KNEE), design_physical)


def partial_spearman(x: np.ndarray, y: np.ndarray, Z: np.ndarray) -> tuple[float, float]:
    """(ρ, p): Spearman ρ of x and y with the columns of Z (n, k) held — the Pearson correlation of the
    residuals of rank(x) and rank(y) after a least-squares fit on a constant and the ranks of Z's
    columns — and its two-sided p from Student's t with n − 2 − k degrees of freedom."""
    n, k = Z.shape
    ranks = np.column_stack([np.ones(n)] + [stats.rankdata(z) for z in Z.T])
    res = [r - ranks @ np.linalg.lstsq(ranks, r, rcond=None)[0] for r in (stats.rankdata(x), stats.rankdata(y))]
    rho = float(np.corrcoef(*res)[0, 1])
    dof = n - 2 - k
    if dof < 1 or not np.isfinite(rho):
        return rho, float("nan")
    t = rho * np.sqrt(dof / max(1.0 - rho * rho, 1e-300))
    return rho, float(2.0 * stats.t.sf(abs(t), dof))


def spring_correlation(objective, X: np.ndarray, seed: int = 0) -> dict:
    """Spearman ρ (p, n, and the paired bootstrap 5–95 % ``rho_5_95``, 1000 resamples seeded by ``seed``)
    of stance time and apex above the standing height (module doc) against the spring probe over
    designs X (P, n). Where the designs have more than the spring's four parameters (mups_leg), also
    ``rho_partial``, ``p_partial``: the same with the other parameters held (:func:`partial_spearman`),
    and ``rho_others``: each other parameter's own ρ with the gait measure (by column of the design
    beyond the spring's four); reported, not bars."""
    tr = objective.rollout(X)
    m = hop_metrics(tr)
    tau = spring_probe(tr.design)
    design = np.asarray(tr.design)
    others = design[:, ParameterSet.morphology]
    gait = {"stance_time": m["stance_time"], "apex": m["apex"] - objective.standing_offsets(design)}
    out = {}
    for key, y in gait.items():
        ok = np.isfinite(y) & ~m["failed"]
        if ok.sum() >= 3 and np.ptp(y[ok]) > 0:
            r = stats.spearmanr(tau[ok], y[ok])
            out[key] = {"rho": float(r.statistic), "p": float(r.pvalue), "n": int(ok.sum()),
                        "rho_5_95": _bootstrap_rho(tau[ok], y[ok], seed)}
            if others.shape[1]:
                rho, p = partial_spearman(tau[ok], y[ok], others[ok])
                out[key].update(rho_partial=rho, p_partial=p,  # (a column held fixed, the spring-only hypercube: NaN)
                                rho_others=[float(stats.spearmanr(z[ok], y[ok]).statistic) if np.ptp(z[ok]) > 0
                                            else float("nan") for z in others.T])
        else:
            out[key] = {"rho": float("nan"), "p": float("nan"), "n": int(ok.sum())}
    return out


def _bootstrap_rho(x: np.ndarray, y: np.ndarray, seed: int) -> list[float]:
    """The 5–95 % percentile interval of Spearman ρ(x, y) over 1000 paired bootstrap resamples (NaN where
    the sample is too small for one: a resample of a few designs can be constant)."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap((x, y), _spearman_along, paired=True, vectorized=True, n_resamples=1000,
                              confidence_level=0.9, method="percentile", rng=np.random.default_rng(seed))
    return [float(res.confidence_interval.low), float(res.confidence_interval.high)]


def _spearman_along(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """Spearman ρ of a and b along ``axis`` for a batch of resamples at once: the Pearson correlation of
    their average ranks (``scipy.stats.spearmanr``'s definition; NaN for a constant resample)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", stats.ConstantInputWarning)
        return stats.pearsonr(stats.rankdata(a, axis=axis), stats.rankdata(b, axis=axis), axis=axis).statistic


def _step_from(objective, state: dict, designs: np.ndarray, fed: np.ndarray) -> np.ndarray:
    """Next-step (v_z, knee speed) (D, 2) from one recorded state for D physical designs, the
    policy fed the designs ``fed`` (D, 4)."""
    D = designs.shape[0]
    ws = objective.simulator.stepper(D)
    models = objective.models_for(designs) if hasattr(objective, "models_for") else None  # mups_leg: each design's model
    if models is not None or ws.models is not None:
        ws.set_models(models)
    ws.reset(designs)
    ws.qpos[:] = state["qpos"]
    ws.qvel[:] = state["qvel"]
    ws.batch.forward()
    ws.extras[:] = state["extras"]
    obs = Observation(*(np.repeat(np.asarray(v)[None], D, axis=0) for v in state["obs"]))
    a = clip_action(np.asarray(objective.policy.query(obs, fed, state["k"], np.repeat(state["last"][None], D, 0)),
                               dtype=float))
    np.copyto(ws.action, a)
    with np.errstate(all="ignore"):
        ws.control_step()
    return np.stack([ws.qvel[:, 1].copy(), ws.qvel[:, 4].copy()], axis=1)


LEAKAGE_STATES = 40  # per phase (module doc)
LEAKAGE_BOOTSTRAP = 1000


def _leakage_ratio(dev_adapt: list[np.ndarray], dev_cf: list[np.ndarray]) -> np.ndarray:
    """Pooled leakage (v_z, knee speed): RMS deviation over designs and states, adapted over counterfactual."""
    ra = np.sqrt((np.concatenate(dev_adapt) ** 2).mean(axis=0))
    rc = np.sqrt((np.concatenate(dev_cf) ** 2).mean(axis=0))
    return ra / np.where(rc > 0, rc, np.nan)


def _leakage_spread(dev_adapt: list[np.ndarray], dev_cf: list[np.ndarray], rng: np.random.Generator) -> dict:
    """The spread of the pooled leakage over the sampled states: its bootstrap 5–95 % interval (states
    resampled with replacement) and the quartiles of the per-state ratios."""
    n = len(dev_adapt)
    boot = np.array([_leakage_ratio([dev_adapt[j] for j in idx], [dev_cf[j] for j in idx])
                     for idx in rng.integers(0, n, (LEAKAGE_BOOTSTRAP, n))])
    per_state = np.array([_leakage_ratio([a], [c]) for a, c in zip(dev_adapt, dev_cf)])
    out = {}
    for j, key in enumerate(("vz", "knee_speed")):
        b, ps = boot[:, j][np.isfinite(boot[:, j])], per_state[:, j][np.isfinite(per_state[:, j])]
        out[key] = {"bootstrap_5_95": [float(v) for v in np.percentile(b, [5, 95])] if b.size else [float("nan")] * 2,
                    "per_state_quartiles": [float(v) for v in np.percentile(ps, [25, 50, 75])] if ps.size
                    else [float("nan")] * 3}
    return out


def one_step_leakage(objective, X: np.ndarray, n_states: int = LEAKAGE_STATES, seed: int = 0) -> dict:
    """Leakage of v_z and knee speed, stance and flight states apart, with its spread (module doc)."""
    tr = objective.rollout(X)
    designs = tr.design
    ps = getattr(objective, "parameters", None)  # the counterfactual: the policy fed the hardware design (all its parameters)
    hardware = NAMED_DESIGNS["nominal"] if ps is None else ps.nominal
    nominal = np.repeat(np.asarray(hardware, dtype=float)[None], designs.shape[0], axis=0)
    rng = np.random.default_rng(seed)
    out = {}
    for phase, flag in (("stance", 1.0), ("flight", 0.0)):
        cand = [(i, k) for i in np.flatnonzero(~tr.failed) for k in range(10, tr.n_steps) if tr.contact[i, k] == flag]
        pick = [cand[j] for j in rng.choice(len(cand), size=min(n_states, len(cand)), replace=False)] if cand else []
        dev_adapt, dev_cf = [], []
        for i, k in pick:
            qpos = np.concatenate([tr.base[i, k], tr.q[i, k]])
            qvel = np.concatenate([tr.base_vel[i, k], tr.qd[i, k]])
            extras = np.array([tr.contact[i, k], tr.angmom[i, k], *tr.com[i, k]])
            obs = (tr.base[i, k], tr.base_vel[i, k], tr.q[i, k], tr.qd[i, k], tr.contact[i, k], tr.angmom[i, k],
                   tr.com[i, k])
            last = tr.action[i, k - 1] if k > 0 else np.zeros(2)
            state = {"qpos": qpos, "qvel": qvel, "extras": extras, "obs": obs, "k": k, "last": last}
            adapt = _step_from(objective, state, designs, designs)
            cf = _step_from(objective, state, designs, nominal)
            dev_adapt.append(adapt - adapt.mean(axis=0))
            dev_cf.append(cf - cf.mean(axis=0))
        if not pick:
            out[phase] = {"vz": float("nan"), "knee_speed": float("nan"), "states": 0}
            continue
        ratio = _leakage_ratio(dev_adapt, dev_cf)
        out[phase] = {"vz": float(ratio[0]), "knee_speed": float(ratio[1]), "states": len(pick),
                      "spread": _leakage_spread(dev_adapt, dev_cf, rng)}
    return out


def grid_objective(objective, n: int) -> np.ndarray:
    """F (n, n) of a 2-D objective on an n×n grid over its box (rows: 2nd parameter)."""
    lo, hi = objective.space.lower, objective.space.upper
    a, b = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    A, Bm = np.meshgrid(a, b)
    return objective.evaluate(np.stack([A.ravel(), Bm.ravel()], axis=1)).reshape(n, n)


def roughness(F: np.ndarray, threshold: float = 0.5) -> float:
    """Fraction of horizontally or vertically neighbouring cells with |ΔF| > threshold."""
    d = np.concatenate([np.abs(np.diff(F, axis=0)).ravel(), np.abs(np.diff(F, axis=1)).ravel()])
    return float((d > threshold).mean())


def local_noise(objective, x: np.ndarray, sigma: float = 1e-4, samples: int = 64, seed: int = 0) -> dict:
    """std (and range) of f(x + σ ε), ε ~ N(0, I) in normalised units, with common random numbers."""
    eps = np.random.default_rng(seed).standard_normal((samples, x.size))
    f = objective.evaluate(np.clip(x[None] + sigma * eps, objective.space.lower, objective.space.upper))
    return {"std": float(f.std()), "min": float(f.min()), "max": float(f.max()), "f0": float(objective.evaluate(x[None])[0])}
