"""Physics-fidelity survey of the MuJoCo MUPS v2 model (issue #12; facts §1.2 ranges, §1.6 sim, §6 "ⓘMJ").

    python -m objectives.mups.diagnostics.fidelity [--random 256] [--seed 0] [--json PATH] [--variant soft_limits]

Over the survey's uniform random 4-D designs (`survey.py`: ``default_rng(seed).uniform`` on the
normalised box) under the reference policy it reports how far the simulation strays from what the
original's PhysX enforces:

- **joint-limit overshoot** of Hip and Knee beyond the joint ``range`` of the MJCF (rad; PhysX limits
  are hard), per design (its worst) and per sample;
- **foot penetration** (mm): −min contact ``dist`` of the foot geom, the PhysX rest offset being 0;
- **peak joint speed** against the URDF's 30 rad/s velocity limit;
- **hop survival** (no fall, no divergence) and the **median apex** of the flights after the first,
  so that a stiffer setting is seen not to cost hops; **touchdowns** per design and **one-step
  stances** (contact for a single control step: bounces, i.e. chatter);
- the **loaded foot's distance to the floor** (contact ``dist`` while the foot carries > 1 N): > 0
  means a contact ``margin`` holds the foot above the floor instead of on it.

Two sampling rates, both from the same model (``sim.load_model``) and the same controller:

1. *control steps* (50 Hz): one batched rollout through the public API
   (``MupsObjective.rollout(X)`` → ``Trajectory`` q, qd, base), all designs;
2. *physics steps* (200 Hz): the Trajectory has no per-physics-step state and no contacts, so the
   same closed loop is replayed here with one ``mujoco.MjData`` per design, stepped serially with
   ``mj_step`` (the controller batched over the designs once per control step, the knee command of
   ``sim.knee_command`` once per physics step, the sensors of the new state by ``mj_step1``, as the
   batch's ``stage=VEL``). Each ``mj_step`` leaves in ``MjData.contact`` the contacts of the state it
   started from, so every physics-step state is sampled once. The replay is checked against the
   batched Trajectory (``replay_max_dq``: max |Δq| at the control steps; 0 = bit-identical); a
   failed candidate's samples after its failure step are dropped, as the Trajectory freezes them.

No library computes these statistics; the loop is a short re-statement of ``sim.Simulator._loop``
for one MjData per design, kept here so the simulator's hot loop stays untouched.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.diagnostics.survey import hop_stats
from objectives.mups.formulas.actuation import pd_target
from objectives.mups.formulas.cost import step_costs
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import Policy
from objectives.mups.sim import clipped_action, knee_command
from objectives.mups.trajectory import Observation

JOINTS = ("Hip", "Knee")
SPEED_LIMIT = 30.0  # rad/s, URDF velocity limit of Hip and Knee (facts §1.2)


# Settings tried for issue #12, applied to the loaded model before the first rollout (``--variant``), so
# that the before/after and the rejected alternatives are re-measured with one command each. Each maps
# (model field, element kind, element names) to the values written there.
_LEG, _FOOT = ("jnt", JOINTS), ("geom", ("foot",))
VARIANTS: dict[str, dict] = {
    "model": {},  # mups_v2.xml as committed
    "soft_limits": {"solref": (_LEG, (0.02, 1.0)), "solimp": (_LEG, (0.9, 0.95, 0.001, 0.5, 2.0)),
                    "margin": (_LEG, 0.0)},  # MuJoCo's default limits: the model before issue #12
    "stiff_reactive_limits": {"solref": (_LEG, (0.01, 1.0)), "solimp": (_LEG, (0.99, 0.999, 0.001, 0.5, 2.0)),
                              "margin": (_LEG, 0.0)},  # the stiffest limit without look-ahead at dt 0.005
    "foot_solimp_stiff": {"solimp": (_FOOT, (0.99, 0.999, 0.001, 0.5, 2.0))},
    "foot_solref_underdamped": {"solref": (_FOOT, (0.01, 0.7))},
    "foot_solref_direct": {"solref": (_FOOT, (-1.5e4, -210.0))},  # direct stiffness/damping, ~1.4x the default's k
    "foot_margin_2mm": {"margin": (_FOOT, 0.002), "solimp": (_FOOT, (0.0001, 0.95, 0.002, 0.9, 4.0))},
    "foot_margin_15mm": {"margin": (_FOOT, 0.015), "solimp": (_FOOT, (0.0001, 0.99, 0.015, 0.75, 2.0))},
}


def apply_variant(model: mujoco.MjModel, name: str) -> None:
    """Write one VARIANTS entry into the model (in place)."""
    for field, ((kind, names), value) in VARIANTS[name].items():
        attr = f"{kind}_{field}"
        for n in names:
            i = model.joint(n).id if kind == "jnt" else model.geom(n).id
            getattr(model, attr)[i] = value


def survey_designs(n: int = 256, seed: int = 0) -> np.ndarray:
    """The survey's designs: n uniform samples of the normalised 4-D box (survey.py's draw)."""
    return np.random.default_rng(seed).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, size=(n, 4))


def joint_ranges(model: mujoco.MjModel) -> np.ndarray:
    """(2, 2) [lower, upper] of Hip and Knee from the compiled model."""
    return np.array([model.jnt_range[model.joint(j).id] for j in JOINTS])


def overshoot(q: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """(..., 2) distance beyond the joint range (0 inside), rad."""
    return np.maximum(ranges[:, 0] - q, 0.0) + np.maximum(q - ranges[:, 1], 0.0)


def _valid_steps(tr, n_samples: int, per_step: int = 1) -> np.ndarray:
    """(P, n_samples) bool: samples before a candidate's failure (the frozen ones are not real)."""
    last = np.where(tr.fail_step >= 0, (tr.fail_step + 1) * per_step, n_samples)
    return np.arange(n_samples)[None, :] < last[:, None]


def control_step_stats(obj: MupsObjective, X: np.ndarray):
    """One batched rollout (public API): per-sample overshoot, speed, and hop statistics."""
    tr = obj.rollout(X)
    ranges = joint_ranges(obj.simulator.model)
    valid = _valid_steps(tr, tr.q.shape[1] - 1)  # states 1..N are the ends of the steps taken
    valid = np.concatenate([np.ones((valid.shape[0], 1), bool), valid], axis=1)
    over = overshoot(tr.q, ranges)  # (P, N+1, 2)
    speed = np.abs(tr.qd)
    ok = ~tr.failed
    hops = hop_stats(tr)
    apex = np.concatenate([a for a, good in zip(hops["apex"], ok) if good and a.size] or [np.array([np.nan])])
    td, short = touchdowns(tr.contact, valid)
    return tr, {"over": over, "speed": speed, "valid": valid, "ok": ok, "apex": apex,
                "diverged": int(tr.diverged.sum()), "fell": int(tr.fell.sum()), "touchdowns": td, "short_stances": short}


def knee_reach(tr, valid: np.ndarray, model: mujoco.MjModel) -> float:
    """Median over the designs of (highest knee angle − knee upper limit), control steps: < 0 where the
    limit stops the knee short of its range (a plain margin would), > 0 where it overshoots."""
    upper = joint_ranges(model)[1, 1]
    return float(np.median(np.where(valid, tr.q[..., 1], -np.inf).max(axis=1) - upper))


def touchdowns(contact: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per design: touchdowns (0→1 of the controller's contact flag) and stances of a single control
    step (1 between two 0s: a bounce or chatter, not a hop's 157 ms stance)."""
    c = np.where(valid, contact, 0.0) > 0.5
    td = (c[:, 1:] & ~c[:, :-1]).sum(axis=1)
    short = (c[:, 1:-1] & ~c[:, :-2] & ~c[:, 2:]).sum(axis=1)
    return td, short


def physics_step_replay(obj: MupsObjective, X: np.ndarray, tr=None) -> dict:
    """Replay the closed loop with one MjData per design, sampling every physics step.

    Returns (P, N·DECIMATION) arrays: foot penetration (m, ≥ 0; 0 without foot contact), the signed
    foot-floor distance (m, inf without a foot contact) and the foot's vertical contact force (N), Hip/Knee
    overshoot (rad, (P, S, 2)), |q̇| (rad/s, (P, S, 2)), and ``replay_max_dq`` against ``tr``."""
    model, settings = obj.simulator.model, obj.sim_settings
    kp, kd = settings.kp_kd
    design = obj.full_design(X)
    P, N, D = design.shape[0], obj.n_steps, C.DECIMATION
    datas = [mujoco.MjData(model) for _ in range(P)]
    foot = model.geom("foot").id
    sadr = lambda name: int(model.sensor_adr[model.sensor(name).id])
    foot_fz, angmom_y, com = sadr("foot_contact") + 2, sadr("angmom") + 1, sadr("com")
    ranges = joint_ranges(model)
    qpos, qvel = np.zeros((P, 5)), np.zeros((P, 5))
    extras = np.zeros((P, 4))  # contact flag, angmom, CoM − hip (x, z): zero at reset, as the batch
    dist = np.full((P, N * D), np.inf)  # signed foot-floor distance of the foot's contacts (inf: none)
    load = np.zeros((P, N * D))  # |vertical contact force| on the foot in that step (N)
    qs, qds = np.zeros((P, N * D, 2)), np.zeros((P, N * D, 2))
    q_ctrl = np.zeros((P, N + 1, 2))
    for d in datas:
        mujoco.mj_resetData(model, d)
        d.qpos[:] = (*C.BASE0, *C.Q0)
        mujoco.mj_forward(model, d)

    def gather():
        for i, d in enumerate(datas):
            qpos[i], qvel[i] = d.qpos, d.qvel

    gather()
    with np.errstate(invalid="ignore", over="ignore"):
        for k in range(-C.WARMUP_STEPS, N):
            if k >= 0:
                q_ctrl[:, k] = qpos[:, 3:5]
                obs = Observation(qpos[:, 0:3].copy(), qvel[:, 0:3].copy(), qpos[:, 3:5].copy(), qvel[:, 3:5].copy(),
                                  extras[:, 0].copy(), extras[:, 1].copy(), extras[:, 2:4].copy())
                action = clipped_action(lambda o, dd: obj.policy.act(o, dd, k), obs, design)
            else:
                action = np.zeros((P, 2))
            targets = pd_target(action)
            for sub in range(D):
                spring = knee_command(qpos[:, 4], qvel[:, 4], targets[:, 1], design, kp, kd, settings.spring)
                s = k * D + sub
                for i, d in enumerate(datas):
                    d.ctrl[0:2] = targets[i]
                    d.ctrl[2] = spring[i]
                    mujoco.mj_step(model, d)
                    if s >= 0:
                        c = d.contact
                        on_foot = (c.geom[:, 0] == foot) | (c.geom[:, 1] == foot)
                        if on_foot.any():
                            dist[i, s] = float(c.dist[on_foot].min())
                            load[i, s] = abs(d.sensordata[foot_fz])
                if s >= 0:
                    qs[:, s], qds[:, s] = qpos[:, 3:5], np.abs(qvel[:, 3:5])  # the state this step started from
                if sub == D - 1:
                    for d in datas:
                        mujoco.mj_step1(model, d)  # position/velocity stages and sensors of the new state
                gather()
            for i, d in enumerate(datas):
                extras[i, 0] = float(abs(d.sensordata[foot_fz]) > C.FOOT_CONTACT_FORCE)
                extras[i, 1] = d.sensordata[angmom_y]
                extras[i, 2:4] = d.sensordata[[com, com + 2]] - d.qpos[0:2]
    q_ctrl[:, N] = qpos[:, 3:5]
    out = {"pen": np.maximum(-dist, 0.0), "dist": dist, "load": load, "over": overshoot(qs, ranges), "speed": qds}
    if tr is not None:
        valid = _valid_steps(tr, N + 1)
        dq = np.abs(q_ctrl - tr.q)[valid]
        out["replay_max_dq"] = float(np.nanmax(dq)) if dq.size else 0.0
        out["valid"] = _valid_steps(tr, N * D, D)
    else:
        out["valid"] = np.ones((P, N * D), bool)
    return out


def _dist(per_sample: np.ndarray, valid: np.ndarray, scale: float = 1.0, tol: float = 0.0) -> dict:
    """Median / q99 / max over the designs' worst values, and the fraction of designs and samples beyond tol."""
    masked = np.where(valid, per_sample, 0.0)
    worst = masked.max(axis=1) * scale
    samples = per_sample[valid] * scale
    return {"design_max_median": float(np.median(worst)), "design_max_q99": float(np.quantile(worst, 0.99)),
            "max": float(worst.max()), "sample_median": float(np.median(samples)),
            "sample_q99": float(np.quantile(samples, 0.99)),
            "frac_designs": float((worst > tol * scale).mean()), "frac_samples": float((samples > tol * scale).mean())}


def fidelity_report(obj: MupsObjective, X: np.ndarray) -> dict:
    """All statistics of the module doc as one JSON-able dict."""
    tr, cs = control_step_stats(obj, X)
    ps = physics_step_replay(obj, X, tr)
    rep = {"n_designs": int(X.shape[0]), "joint_range": joint_ranges(obj.simulator.model).tolist(),
           "survival": float(cs["ok"].mean()), "fell": cs["fell"], "diverged": cs["diverged"],
           "apex_median": float(np.nanmedian(cs["apex"])), "replay_max_dq": ps["replay_max_dq"],
           "touchdowns_median": float(np.median(cs["touchdowns"])),
           "knee_reach_median_rad": knee_reach(tr, cs["valid"], obj.simulator.model),
           "short_stances": int(cs["short_stances"].sum()),
           "control_steps": {}, "physics_steps": {}}
    for rate, st in (("control_steps", cs), ("physics_steps", ps)):
        for j, name in enumerate(JOINTS):
            rep[rate][f"{name.lower()}_overshoot_rad"] = _dist(st["over"][..., j], st["valid"])
            rep[rate][f"{name.lower()}_speed_rad_s"] = _dist(st["speed"][..., j], st["valid"], tol=SPEED_LIMIT)
    contact = ps["valid"] & (ps["pen"] > 0)
    rep["physics_steps"]["foot_penetration_mm"] = _dist(ps["pen"], ps["valid"], scale=1e3)
    rep["physics_steps"]["foot_penetration_mm"]["in_contact_median"] = float(np.median(ps["pen"][contact]) * 1e3) if contact.any() else 0.0
    loaded = ps["valid"] & (ps["load"] > C.FOOT_CONTACT_FORCE)  # the foot carries load: where does it stand?
    gap = ps["dist"][loaded] * 1e3
    rep["physics_steps"]["loaded_foot_clearance_mm"] = {  # > 0: the foot is held above the floor (a margin's float)
        "median": float(np.median(gap)), "q01": float(np.quantile(gap, 0.01)), "q99": float(np.quantile(gap, 0.99)),
        "max": float(gap.max()), "frac_samples_loaded": float(loaded[ps["valid"]].mean())}
    return rep


def format_table(rep: dict) -> str:
    """The fidelity report (from :func:`measure`) as a text table."""
    lines = [(f"{rep['n_designs']} designs: survival {rep['survival']:.1%} (fell {rep['fell']}, diverged "
              f"{rep['diverged']}), median apex {rep['apex_median']:.3f} m, touchdowns per design {rep['touchdowns_median']:g} "
              f"(median), one-step stances {rep['short_stances']}, knee's highest angle − limit {rep['knee_reach_median_rad']:+.4f} rad "
              f"(median), replay max |dq| {rep['replay_max_dq']:.2e} rad"),
             "| quantity | rate | design-max median | design-max q99 | max | sample q99 | designs > tol | samples > tol |",
             "|---|---|---|---|---|---|---|---|"]
    for rate in ("control_steps", "physics_steps"):
        for key, s in rep[rate].items():
            if "design_max_median" not in s:
                continue
            lines.append(f"| {key} | {rate.split('_')[0]} | {s['design_max_median']:.4g} | {s['design_max_q99']:.4g} | "
                         f"{s['max']:.4g} | {s['sample_q99']:.4g} | {s['frac_designs']:.1%} | {s['frac_samples']:.2%} |")
    lines.append(f"(tol: 0 for overshoot and penetration, {SPEED_LIMIT:g} rad/s for speed; penetration median "
                 f"while the foot touches: {rep['physics_steps']['foot_penetration_mm']['in_contact_median']:.3g} mm)")
    g = rep["physics_steps"]["loaded_foot_clearance_mm"]
    lines.append(f"foot-floor distance while the foot carries > {C.FOOT_CONTACT_FORCE:g} N ({g['frac_samples_loaded']:.1%} of "
                 f"physics steps): median {g['median']:+.3g} mm, q01 {g['q01']:+.3g}, q99 {g['q99']:+.3g}, "
                 f"max {g['max']:+.3g} (> 0: held above the floor)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- deviations (README table)
# One small measurement per row of the README's "Deviations from the original" that needs a number no
# other command prints (``--deviations``): gains, standing cost (fall penalty scale), SRB constants,
# fixed slice parameters, gait clock. Each is a handful of batched rollouts (seconds).


def variant_objective(variant: str = "model", threads: int = 1, **settings) -> MupsObjective:
    """A MupsObjective with one VARIANTS entry written into its model (before its first rollout)."""
    obj = MupsObjective(threads=threads, **settings)
    apply_variant(obj.simulator.model, variant)
    return obj


class HoldDefaultPose(Policy):
    """a = 0 at every step: the PD holds the default joint angles (a standing robot, facts §3 action map)."""

    name = "hold_default_pose"

    def act(self, obs, design, k):
        return np.zeros((design.shape[0], 2))

    def forward(self, obs, actions, design):
        import torch
        return torch.zeros(actions.shape, dtype=torch.float64)


def standing_cost(obj: MupsObjective) -> dict:
    """Per-step cost (our cost settings, facts §5) of the robot standing at the default pose at the
    objective's x0, next to the fall penalty per remaining step: how much a fall costs in standing steps."""
    tr = obj.simulator.rollout(obj.full_design(obj.space.x0[None, :]), HoldDefaultPose(), obj.n_steps)
    terms = step_costs(obj.model.heat_torque(tr), tr.z_next, tr.base_vel[:, 1:, 0], tr.qd[:, 1:], obj.model.cost)
    counted = tr.counted[0]  # the steps before a fall (a = 0 does not balance pitch: the robot tips over)
    per_step = {k: float(v[0][counted].mean()) for k, v in terms.items()}
    total = sum(per_step.values())
    return {"fell": bool(tr.failed[0]), "reason": tr.reason[0], "steps_counted": int(counted.sum()),
            "hip_height_m": float(tr.z_next[0][counted].mean()), "per_step": per_step,
            "per_step_total": total, "fall_penalty_per_step": obj.fall_penalty_per_step,
            "penalty_over_standing": obj.fall_penalty_per_step / total}


def _hop_summary(obj: MupsObjective, X: np.ndarray) -> dict:
    tr, cs = control_step_stats(obj, X)
    ev = obj.evaluation_from(tr)
    return {"survival": float(cs["ok"].mean()), "fell": cs["fell"], "diverged": cs["diverged"],
            "apex_median": float(np.nanmedian(cs["apex"])), "fitness_median": float(np.median(ev.fitness)),
            "touchdowns_median": float(np.median(cs["touchdowns"])), "short_stances": int(cs["short_stances"].sum())}


def gains_comparison(X: np.ndarray, threads: int, variant: str = "model") -> dict:
    """``objective.sim.gains`` consistent (40/1.0) vs original (35/1.5): hops over X and the BSF-scale
    fitness at the 4-D start x0 (facts §3 gain mismatch)."""
    out = {}
    for gains in ("consistent", "original"):
        obj = variant_objective(variant, threads, sim={"gains": gains})
        x0 = obj.evaluate_detailed(obj.space.x0[None, :])
        out[gains] = {**_hop_summary(obj, X), "fitness_x0": float(x0.fitness[0]), "flagged_x0": bool(x0.flagged[0])}
    return out


def fixed_comparison(grid: int, threads: int, variant: str = "model") -> dict:
    """``objective.fixed`` nominal (l_r 0.10, l_c 0.02) vs centre (0.11, 0.03) on the slice: the grid
    optimum (the survey's grid) and the fitness at the slice's x0."""
    out = {}
    for fixed in ("nominal", "centre"):
        obj = variant_objective(variant, threads, name="mups_slice", active=["k_s", "l_0"], fixed=fixed,
                                x0_physical=[8000.0, 0.10])
        sp = obj.space
        K, L = np.meshgrid(np.linspace(sp.lower[0], sp.upper[0], grid), np.linspace(sp.lower[1], sp.upper[1], grid))
        X = np.stack([K.ravel(), L.ravel()], axis=1)
        ev = obj.evaluate_detailed(X)
        f = np.where(ev.flagged, np.inf, ev.fitness)
        best = obj.full_design(X[[int(np.argmin(f))]])[0]
        out[fixed] = {"fixed_l_r_l_c": obj.base_design[2:].tolist(), "grid_best": best[:2].tolist(),
                      "grid_best_fitness": float(f.min()), "survival": float((~ev.flagged).mean()),
                      "fitness_x0": float(obj.evaluate(sp.x0[None, :])[0])}
    return out


def srb_constants(threads: int) -> dict:
    """``objective.surrogate.srb`` model vs original: the SRB's mass and pitch inertia (facts §6)."""
    out = {}
    for srb in ("model", "original"):
        p = MupsObjective(surrogate={"srb": srb}, threads=threads).model.srb
        out[srb] = {"mass_kg": float(p.mass), "pitch_inertia_kg_m2": float(p.pitch_inertia)}
    return out


def deviations_report(X: np.ndarray, threads: int, grid: int = 16, variant: str = "model") -> dict:
    """Every number of the README's deviations table that ``fidelity_report`` does not give, under one
    model variant (``--variant soft_limits``: the survey's slice grid before the joint-limit change)."""
    obj = variant_objective(variant, threads)
    return {"variant": variant, "standing": standing_cost(obj), "gains": gains_comparison(X, threads, variant),
            "fixed": fixed_comparison(grid, threads, variant), "srb": srb_constants(threads),
            "gait_period_s": C.CONTROL_DT * obj.n_steps / _hop_summary(obj, X)["touchdowns_median"]}


def main(argv=None) -> int:
    """Entry of ``python -m objectives.mups.diagnostics.fidelity``: measure, print the table, optionally write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=256, help="number of uniform random 4-D designs (survey's draw)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draw (survey's default 0)")
    ap.add_argument("--threads", type=int, default=2, help="threads of the batched rollout")
    ap.add_argument("--json", type=Path, default=None, help="write the report here (default: stdout only)")
    ap.add_argument("--variant", default="model", help=f"model settings to measure, one of {', '.join(VARIANTS)}")
    ap.add_argument("--deviations", action="store_true",
                    help="instead: the README deviations table's other numbers (gains, standing cost, SRB, fixed, gait)")
    args = ap.parse_args(argv)
    if args.random < 1:
        print(f"fidelity: --random: must be >= 1, got {args.random}", file=sys.stderr)
        return 2
    if args.variant not in VARIANTS:
        print(f"fidelity: --variant: unknown {args.variant!r}; allowed: {', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    if args.deviations:
        text = json.dumps(deviations_report(survey_designs(args.random, args.seed), args.threads,
                                                variant=args.variant), indent=2)
        print(text)
        if args.json is not None:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(text + "\n")
        return 0
    obj = MupsObjective(threads=args.threads)
    apply_variant(obj.simulator.model, args.variant)  # before the first rollout builds the batch from it
    rep = {"variant": args.variant, **fidelity_report(obj, survey_designs(args.random, args.seed))}
    print(format_table(rep))
    text = json.dumps(rep, indent=2)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
