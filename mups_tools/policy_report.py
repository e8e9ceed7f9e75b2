"""``python -m mups_tools.policy_report [objective/policy=learned]``: the learned-policy issue's
measurements for one policy, so both policies are measured the same way (metrics:
:mod:`objectives.mups.diagnostics.gait_metrics`; definitions: docs/policies.md, "Measuring how much the design shapes the gait").

Writes ``report.json`` and ``report.md`` into its run directory:
- survival: the share of ``random_designs`` uniform 4-D designs and of the ``slice_grid``² mups_slice
  grid that complete the rollout without a fall, and how many diverged;
- hopping (survivors of the random set): touchdowns in 2 s, median apex over hops 2+, stance and
  flight time, lift-off height and knee angle, final |x| (at a commanded speed ``cost.v_des``: the
  distance from the path x = v_des·t) and the mean forward speed;
- apex budget (:mod:`objectives.mups.diagnostics.apex_budget`): the highest apex a gait that follows the 0.4 s
  clock can reach in this model, and the flight the apex bar needs (at full extension and at the
  policy's own lift-off height);
- design dependence: one-step leakage (v_z, knee speed; stance and flight) and Spearman ρ of stance
  time and apex (above each design's standing height) against τ_s(q = −1.9), with its bootstrap
  interval, over ``lhs_designs`` Latin-hypercube designs (of the problem's
  box; a problem with more than the spring's parameters, mups_leg, also gets the same correlation over
  a spring-only hypercube with the others at their fixed values, reported, not a bar);
- surrogate height signal: ``norm_ratio_height`` / ``cos_height`` medians of
  :func:`surge_bench.gradquality.gradquality` on the slice grid (with a speed term, ``cost.w_speed`` > 0:
  also ``norm_ratio_speed`` / ``cos_speed`` / ``fd_share_speed``, reported, not a bar);
- smoothness: roughness of the ``roughness_grid``² slice and local noise at the ``noise.at`` designs;
- bars: every measurement above against the learned-policy issue's bars (:mod:`mups_tools.policy_bars`).
Gait metrics use one rollout per design from the facts' start; the objective values (surrogate height
signal, roughness, local noise) use the configured objective, ``objective.starts`` included. Every
measurement uses the configured objective's policy and cost (``objective=mups_forward``: its policy
commanded ``cost.v_des``, its speed term); the slice is that objective with k_s and l_0 active.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from hydra import compose
from omegaconf import DictConfig, OmegaConf, open_dict

from mups_tools.policy_bars import check, summary
from objectives.mups import constants as C
from objectives.mups.diagnostics import gait_metrics as G
from objectives.mups.diagnostics.apex_budget import apex_budget, flight_for_apex, hops_against_budget
from objectives.mups.parameters import ParameterSet
from objectives.mups.starts import offsets_from
from surge_bench.cli import hydra_entry
from surge_bench.provenance import git_commit, versions
from surge_bench.records import now_iso, write_json
from surge_bench.run import instantiate_plugin

log = logging.getLogger("mups_tools.policy_report")


def _gait_name(key: str) -> str:
    """How the report names a gait measure of gait_metrics.spring_correlation."""
    return "apex above the standing height" if key == "apex" else key


def _objective_config(cfg: DictConfig, name: str, **over) -> DictConfig:
    """The configured objective's node (its policy, cost, simulator and surrogate settings: ``mups``,
    ``mups_forward``, ...), as itself (``name`` 'mups') or as its 2-D hardware slice ('mups_slice':
    k_s and l_0 active from the slice's start; named ``mups_slice`` for mups, ``<name>_slice`` else)."""
    oc = OmegaConf.to_container(cfg.objective, resolve=True)
    if name == "mups_slice":
        own = oc.get("name", "mups")
        oc.update(name="mups_slice" if own == "mups" else f"{own}_slice", active=["k_s", "l_0"],
                  x0_physical=list(C.X0_PHYSICAL_SLICE))
    oc.update(over)
    return OmegaConf.create(oc)


def _objective(cfg: DictConfig, name: str, **over):
    """:func:`_objective_config`, built."""
    return instantiate_plugin(_objective_config(cfg, name, **over), "objective")


def _spring_only_designs(obj, n: int, seed: int):
    """A Latin hypercube over the spring's 4-D box (facts §4) with every other active parameter at the
    objective's fixed value (mups_leg: the hardware morphology), as the problem's normalised designs;
    None when the problem has no parameter beyond the spring's."""
    names = list(obj.space.names)
    if not set(names) - set(C.PARAM_NAMES):
        return None
    L4 = G.latin_hypercube(n, seed)
    base = obj.model.base_design[list(obj.model.active)] / obj.space.nominal
    X = np.repeat(base[None], n, axis=0)
    for j, name in enumerate(names):
        if name in C.PARAM_NAMES:
            X[:, j] = L4[:, C.PARAM_NAMES.index(name)]
    return X


def _med(v) -> float:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else float("nan")


def policy_report(cfg: DictConfig, run_dir: Path) -> dict:
    """Measure one policy (survival, hopping, leakage, spring correlation, ...); write report.json/.md."""
    single = {"starts": {"count": 1, "height": 0.0}}  # gait metrics: one rollout per design, the facts' start
    obj = _objective(cfg, "mups", **single)
    sl = _objective(cfg, "mups_slice", **single)
    starts = cfg.objective.get("starts")
    one_start = len(offsets_from(OmegaConf.to_container(starts) if starts else None)) == 1
    obj_f, sl_f = (obj, sl) if one_start else (_objective(cfg, "mups"), _objective(cfg, "mups_slice"))  # as configured
    rng = np.random.default_rng(cfg.seed)
    space = obj.space  # the problem's own box, any dimension (mups: the 4-D box of facts §4)
    X = rng.uniform(space.lower, space.upper, (int(cfg.random_designs), len(space.names)))
    tr = obj.rollout(X)
    v_des = float(obj.cost_settings.v_des)  # the commanded speed (mups_forward): the path the hops should follow
    hop = G.hop_metrics(tr, v_des)
    ok = ~tr.failed
    n = int(cfg.slice_grid)
    lo, hi = sl.space.lower, sl.space.upper
    A, B = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    tr_slice = sl.rollout(np.stack([A.ravel(), B.ravel()], 1))
    report = {
        "problem": {"name": str(cfg.objective.name), "dim": int(len(space.names)), "names": list(space.names),
                    **({"payload": obj.payload.as_dict()} if getattr(obj, "payload", None) is not None else {})},
        "policy": obj.model.policy.describe(),
        "objective": {"name": str(cfg.objective.name), "v_des": v_des, "w_speed": float(obj.cost_settings.w_speed)},
        "starts": {"count": len(obj_f.model.starts), "offsets": list(obj_f.model.starts)},
        "survival": {"random_4d": float(ok.mean()), "random_4d_n": int(ok.size), "diverged_4d": int(tr.diverged.sum()),
                     "slice_grid": float(1 - tr_slice.failed.mean()), "slice_grid_n": int(tr_slice.failed.size),
                     "diverged_slice": int(tr_slice.diverged.sum())},
        "hopping": {"touchdowns_median": _med(hop["touchdowns"][ok]),
                    "touchdowns_ge4_share": float((hop["touchdowns"][ok] >= 4).mean()) if ok.any() else float("nan"),
                    "apex_median": _med(hop["apex"][ok]), "final_abs_x_median": _med(hop["final_abs_x"][ok]),
                    "mean_speed_median": _med(hop["mean_speed"][ok]),
                    "stance_time_median": _med(hop["stance_time"][ok]),
                    "flight_time_median": _med(hop["flight_time"][ok]),
                    "liftoff_height_median": _med(hop["liftoff_height"][ok]),
                    "liftoff_knee_median": _med(hop["liftoff_knee"][ok])},
    }
    budget = apex_budget(obj.simulator.model)
    lift = report["hopping"]["liftoff_height_median"]
    report["apex_budget"] = {**budget, "flight_needed_at_liftoff_s": flight_for_apex(budget["apex_band"][0], lift)
                             if np.isfinite(lift) else float("nan"),
                             **hops_against_budget(G.survivor_hops(tr), budget)}
    L = G.latin_hypercube(int(cfg.lhs_designs), int(cfg.seed), space.lower, space.upper)
    report["leakage"] = G.one_step_leakage(obj, L, int(cfg.leakage_states), int(cfg.seed))
    report["spring_correlation"] = G.spring_correlation(obj, L, int(cfg.seed))
    spring_only = _spring_only_designs(obj, int(cfg.lhs_designs), int(cfg.seed))
    if spring_only is not None:  # mups_leg: the spring's share of the gait, the morphology at its fixed values (not a bar)
        report["spring_correlation_spring_only"] = G.spring_correlation(obj, spring_only, int(cfg.seed))
    F = G.grid_objective(sl_f, int(cfg.roughness_grid))
    report["roughness"] = {"grid": int(cfg.roughness_grid), "threshold": float(cfg.roughness_threshold),
                           "fraction": G.roughness(F, float(cfg.roughness_threshold)),
                           "fraction_above_1": G.roughness(F, 1.0)}
    report["local_noise"] = []
    for d in cfg.noise.at:
        x = np.asarray(d, float) / space.nominal
        report["local_noise"].append({"design": list(map(float, d)), "sigma": float(cfg.noise.sigma),
                                      **G.local_noise(obj_f, x, float(cfg.noise.sigma), int(cfg.noise.samples), int(cfg.seed))})
    if int(cfg.gradquality_grid) > 0:
        from surge_bench.gradquality import gradquality

        gq = compose("gradquality", overrides=[f"grid={int(cfg.gradquality_grid)}", "objective=mups_slice"])
        with open_dict(gq):
            gq.objective = _objective_config(cfg, "mups_slice")  # the configured problem's slice: policy, cost, starts
            gq.objective.surrogate.detail = True
        frame = gradquality(gq, run_dir / "gradquality")
        report["surrogate_height"] = {k: _med(frame[k]) for k in ("norm_ratio_height", "cos_height", "cos", "norm_ratio")
                                      if k in frame}
        if float(obj.cost_settings.w_speed) > 0:  # mups_forward: the speed term's gradient against its FD, and its FD share
            report["surrogate_speed"] = {k: _med(frame[k]) for k in ("norm_ratio_speed", "cos_speed", "fd_share_speed")
                                         if k in frame}
    report["bars"] = check(report)
    report.update(versions=versions(), git_commit=git_commit(), end_time=now_iso(), kind="policy_report")
    write_json(run_dir / "report.json", report)
    (run_dir / "report.md").write_text(render(report))
    log.info("%s\n-> %s", render(report), run_dir)
    return report


def _box(r: dict) -> str:
    """"4-D designs" (a report of mups), or the problem's: "4-D designs of mups_payload's box"."""
    p = r.get("problem")
    if p is None:
        return "4-D designs"
    return f"{p['dim']}-D designs of {p['name']}'s box" + (f" (payload {p['payload']})" if "payload" in p else "")


def _path_line(r: dict) -> str:
    """Final |x| (hopping in place) or, at a commanded speed, the distance from the path x = v_des·t
    and the mean speed (reports before commands existed lack both keys: final |x| alone)."""
    h, v = r["hopping"], r.get("objective", {}).get("v_des", 0.0)
    speed = f", mean forward speed {h['mean_speed_median']:+.3f} m/s" if "mean_speed_median" in h else ""
    if v:
        return f"final |x − v_des·t| {h['final_abs_x_median']:.3f} m (v_des {v:g} m/s){speed}"
    return f"final |x| {h['final_abs_x_median']:.3f} m{speed}"


def render(r: dict) -> str:
    """The policy report as Markdown."""
    s, h = r["survival"], r["hopping"]
    K = r.get("starts", {"count": 1})["count"]
    objective = "one start (facts §1.6)" if K == 1 else f"the mean over {K} starts (objective.starts)"
    lines = [f"# Policy report: {r['policy']}", "",
             f"- objective: {objective} for the surrogate, roughness and noise; gait metrics from one start",
             f"- survival: {s['random_4d']:.1%} of {s['random_4d_n']} random {_box(r)} ({s['diverged_4d']} diverged), "
             f"{s['slice_grid']:.1%} of the {s['slice_grid_n']}-point slice grid ({s['diverged_slice']} diverged)",
             f"- hopping: median {h['touchdowns_median']:.0f} touchdowns in 2 s ({h['touchdowns_ge4_share']:.0%} with ≥ 4), "
             f"apex over hops 2+ {h['apex_median']:.3f} m, stance {h['stance_time_median']:.3f} s, "
             + _path_line(r)]
    if "apex_budget" in r:
        b, c = r["apex_budget"], r["apex_budget"]["clock"]
        lines.append(f"- flight {h['flight_time_median']:.3f} s, lift-off at hip height {h['liftoff_height_median']:.3f} m "
                     f"(knee {h['liftoff_knee_median']:.3f} rad)")
        lines.append(f"- apex budget of the clock: lift-off ≤ {b['standing_height_max_m']:.3f} m (knee at its limit); "
                     f"flight {c['flight_s']:.3f} s (continuous schedule) → apex ≤ {b['apex_max_continuous_m']:.3f} m, "
                     f"≤ {c['flight_max_s']:.2f} s without losing a tick of {c['ticks_per_period']} → apex ≤ "
                     f"{b['apex_max_ticks_m']:.3f} m; apex {b['apex_band'][0]:.2f} m needs {b['flight_needed_s']:.3f} s "
                     f"of flight at full extension, {b['flight_needed_at_liftoff_s']:.3f} s from the policy's lift-off")
        if "hops" in b:
            lines.append(f"- its {b['hops']} hops: apex {b['apex_below_bound_median_m']:.3f} m (median) below the ballistic "
                         f"apex of their flight time from full extension; {b['flights_over_tick_limit']:.0%} fly longer "
                         f"than {c['flight_max_s']:.2f} s (lose clock ticks)")
    for phase, v in r["leakage"].items():
        line = f"- one-step leakage ({phase}, {v['states']} states): v_z {v['vz']:.3f}, knee speed {v['knee_speed']:.3f}"
        if "spread" in v:
            sp = v["spread"]
            line += "; " + ", ".join(
                f"{name} bootstrap 5–95 % [{sp[k]['bootstrap_5_95'][0]:.3f}, {sp[k]['bootstrap_5_95'][1]:.3f}], "
                f"per-state quartiles {'/'.join(format(q, '.2f') for q in sp[k]['per_state_quartiles'])}"
                for k, name in (("vz", "v_z"), ("knee_speed", "knee")))
        lines.append(line)
    names = r.get("problem", {}).get("names", [])[ParameterSet.morphology]
    for key, v in r["spring_correlation"].items():
        lines.append(f"- Spearman ρ of {_gait_name(key)} vs τ_s(q = −1.9): {v['rho']:+.2f} (p {v['p']:.2g}, n {v['n']}"
                     + (f", bootstrap 5–95 % [{v['rho_5_95'][0]:+.2f}, {v['rho_5_95'][1]:+.2f}]" if "rho_5_95" in v else "")
                     + ")"
                     + (f"; with the other design parameters held (partial, not a bar) {v['rho_partial']:+.2f} "
                        f"(p {v['p_partial']:.2g})" if "rho_partial" in v else "")
                     + ("; each other parameter's own ρ: " + ", ".join(f"{n} {x:+.2f}" for n, x in zip(names, v["rho_others"]))
                        if v.get("rho_others") else ""))
    for key, v in r.get("spring_correlation_spring_only", {}).items():
        lines.append(f"- the same over a spring-only hypercube (the other parameters at their fixed values; not a bar): "
                     f"{_gait_name(key)} {v['rho']:+.2f} (p {v['p']:.2g}, n {v['n']})")
    if "surrogate_height" in r:
        lines.append("- surrogate (slice grid medians): " + ", ".join(f"{k} {v:.3f}" for k, v in r["surrogate_height"].items()))
    if r.get("surrogate_speed"):
        lines.append("- surrogate speed term (slice grid medians): "
                     + ", ".join(f"{k} {v:.3f}" for k, v in r["surrogate_speed"].items()))
    ro = r["roughness"]
    lines.append(f"- roughness ({ro['grid']}² slice): {ro['fraction']:.3f} of neighbours differ by > {ro['threshold']} "
                 f"({ro['fraction_above_1']:.3f} by > 1)")
    for v in r["local_noise"]:
        lines.append(f"- local noise at {v['design']}: std {v['std']:.3f} (σ {v['sigma']:g}; f {v['f0']:.3f}, "
                     f"range [{v['min']:.3f}, {v['max']:.3f}])")
    lines.append(f"- the learned-policy issue's bars (mups_tools/policy_bars.py): {summary(r)}")
    return "\n".join(lines) + "\n"


cli = hydra_entry("policy_report", policy_report)


if __name__ == "__main__":
    cli()
