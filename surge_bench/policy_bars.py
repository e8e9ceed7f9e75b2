"""The learned-policy issue's bars, read off one policy report (``surge_bench.policy_report``'s JSON).

``check(report)`` gives one row per bar — its name, the measured value, the bar as text, whether it is
met and whether it is a bar or only an aim — so every report, table and note reads the bars the same
way. The definitions of the measurements are the report's (``shared/reference/design_dependence.md``);
this module only compares them with the issue's numbers:

- survival ≥ 95 % of the random 4-D designs and ≥ 99 % of the slice grid, none diverged;
- hopping: median touchdowns ≥ 4, median apex over hops 2+ in [0.45, 0.55] m, median final |x| < 0.5 m;
- design dependence: one-step leakage ≥ 0.3 (the smallest of v_z and knee speed, stance and flight),
  |Spearman ρ| of stance time *or* apex against τ_s ≥ 0.5, norm_ratio_height ≥ 0.1 with cos_height > 0;
- aims (reported, not bars): roughness ≤ 0.2, local noise ≤ 0.1 at the first ``noise.at`` design (the
  report's convention: the benchmark's best 4-D design).

A measurement the report lacks (no gradquality grid, no noise design) is ``None`` and not met.
"""
from __future__ import annotations

import math

APEX_BAND = (0.45, 0.55)


def _finite(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _min_leakage(report: dict) -> float | None:
    vals = [_finite(v[k]) for v in report.get("leakage", {}).values() for k in ("vz", "knee_speed")]
    vals = [v for v in vals if v is not None]
    return min(vals) if vals else None


def _max_abs_rho(report: dict) -> float | None:
    vals = [_finite(v["rho"]) for v in report.get("spring_correlation", {}).values()]
    vals = [abs(v) for v in vals if v is not None]
    return max(vals) if vals else None


def _height_signal(report: dict) -> tuple[float | None, float | None]:
    sh = report.get("surrogate_height", {})
    return _finite(sh.get("norm_ratio_height")), _finite(sh.get("cos_height"))


def check(report: dict) -> list[dict]:
    """One row per bar and aim: {name, value, bar, met, kind} (module doc)."""
    s, h = report["survival"], report["hopping"]
    ratio, cos = _height_signal(report)
    noise = report.get("local_noise") or []
    rows = [
        ("survival_4d", _finite(s["random_4d"]), "≥ 0.95", lambda v: v >= 0.95, "bar"),
        ("survival_slice", _finite(s["slice_grid"]), "≥ 0.99", lambda v: v >= 0.99, "bar"),
        ("diverged", float(s["diverged_4d"] + s["diverged_slice"]), "= 0", lambda v: v == 0, "bar"),
        ("touchdowns", _finite(h["touchdowns_median"]), "≥ 4", lambda v: v >= 4, "bar"),
        ("apex_m", _finite(h["apex_median"]), f"in [{APEX_BAND[0]}, {APEX_BAND[1]}]",
         lambda v: APEX_BAND[0] <= v <= APEX_BAND[1], "bar"),
        ("final_abs_x_m", _finite(h["final_abs_x_median"]), "< 0.5", lambda v: v < 0.5, "bar"),
        ("leakage_min", _min_leakage(report), "≥ 0.3", lambda v: v >= 0.3, "bar"),
        ("abs_rho_max", _max_abs_rho(report), "≥ 0.5", lambda v: v >= 0.5, "bar"),
        ("norm_ratio_height", ratio, "≥ 0.1", lambda v: v >= 0.1, "bar"),
        ("cos_height", cos, "> 0", lambda v: v > 0, "bar"),
        ("roughness", _finite(report["roughness"]["fraction"]), "≤ 0.2", lambda v: v <= 0.2, "aim"),
        ("local_noise", _finite(noise[0]["std"]) if noise else None, "≤ 0.1", lambda v: v <= 0.1, "aim"),
    ]
    return [{"name": n, "value": v, "bar": text, "met": v is not None and bool(ok(v)), "kind": kind}
            for n, v, text, ok, kind in rows]


def summary(report: dict) -> str:
    """One line: how many bars are met and which bars and aims are not, with their values."""
    rows = check(report)
    bars = [r for r in rows if r["kind"] == "bar"]
    missed = [r for r in rows if not r["met"] and (r["kind"] == "bar" or r["value"] is not None)]
    fmt = lambda r: f"{r['name']} {'–' if r['value'] is None else format(r['value'], '.3g')} ({r['kind']} {r['bar']})"
    line = f"{sum(r['met'] for r in bars)} of {len(bars)} bars met"
    return line + ("; not met: " + ", ".join(fmt(r) for r in missed) if missed else "")
