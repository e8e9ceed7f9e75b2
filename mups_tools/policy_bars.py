"""The learned-policy issue's bars, read off one policy report (``mups_tools.policy_report``'s JSON).

``check(report)`` gives one row per bar — its name, the measured value, the bar as text, whether it is
met and whether it is a bar or only an aim — so every report, table and note reads the bars the same
way. The definitions of the measurements are the report's (docs/policies.md, "Measuring how much the design
shapes the gait");
this module only compares them with the issue's numbers:

- survival ≥ 95 % of the random 4-D designs and ≥ 99 % of the slice grid, none diverged;
- hopping: median touchdowns ≥ 4, median apex over hops 2+ in
  ``apex_budget.APEX_BAND`` = [0.40, 0.46] m (why: its docstring), median final |x| < 0.5 m;
- design dependence: one-step leakage ≥ 0.3 (the smallest of v_z and knee speed, stance and flight),
  |Spearman ρ| of stance time *or* apex against τ_s ≥ 0.5, norm_ratio_height ≥ 0.1 with cos_height > 0;
- aims (reported, not bars): roughness ≤ 0.2, local noise ≤ 0.1 at the first ``noise.at`` design (the
  report's convention: the benchmark's best 4-D design).

A measurement the report lacks (no gradquality grid, no noise design) is ``None`` and not met. The
issue's speed bar is not a report's: ``python -m mups_tools.bench`` measures it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from objectives.mups.diagnostics.apex_budget import APEX_BAND

INF = math.inf


@dataclass(frozen=True)
class Bar:
    """A bar (or aim) as an interval of allowed values; ``lo_open``/``hi_open``: the end itself is not allowed."""

    name: str
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    kind: str = "bar"

    def met(self, v: float | None) -> bool:
        """Whether a measured value lies in the allowed interval (a missing one does not)."""
        if v is None:
            return False
        return (v > self.lo if self.lo_open else v >= self.lo) and (v < self.hi if self.hi_open else v <= self.hi)

    @property
    def text(self) -> str:
        """The bar as the issue writes it: ≥ 0.95, < 0.5, in [0.4, 0.46], = 0."""
        if self.lo == self.hi:
            return f"= {self.lo:g}"
        if self.hi == INF:
            return f"{'>' if self.lo_open else '≥'} {self.lo:g}"
        if self.lo == -INF:
            return f"{'<' if self.hi_open else '≤'} {self.hi:g}"
        return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"


BARS = (Bar("survival_4d", lo=0.95), Bar("survival_slice", lo=0.99), Bar("diverged", lo=0, hi=0),
        Bar("touchdowns", lo=4), Bar("apex_m", lo=APEX_BAND[0], hi=APEX_BAND[1]), Bar("final_abs_x_m", hi=0.5, hi_open=True),
        Bar("leakage_min", lo=0.3), Bar("abs_rho_max", lo=0.5), Bar("norm_ratio_height", lo=0.1),
        Bar("cos_height", lo=0, lo_open=True), Bar("roughness", hi=0.2, kind="aim"),
        Bar("local_noise", hi=0.1, kind="aim"))
BAR = {b.name: b for b in BARS}


def _finite(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _least(values) -> float | None:
    vals = [v for v in map(_finite, values) if v is not None]
    return min(vals) if vals else None


def measured(report: dict) -> dict[str, float | None]:
    """The value of every bar's measurement in one report (None where the report lacks it)."""
    s, h, sh = report["survival"], report["hopping"], report.get("surrogate_height", {})
    rho = [_finite(v["rho"]) for v in report.get("spring_correlation", {}).values()]
    rho = [abs(v) for v in rho if v is not None]
    noise = report.get("local_noise") or []
    return {"survival_4d": _finite(s["random_4d"]), "survival_slice": _finite(s["slice_grid"]),
            "diverged": float(s["diverged_4d"] + s["diverged_slice"]),
            "touchdowns": _finite(h["touchdowns_median"]), "apex_m": _finite(h["apex_median"]),
            "final_abs_x_m": _finite(h["final_abs_x_median"]),
            "leakage_min": _least(v[k] for v in report.get("leakage", {}).values() for k in ("vz", "knee_speed")),
            "abs_rho_max": max(rho) if rho else None,
            "norm_ratio_height": _finite(sh.get("norm_ratio_height")), "cos_height": _finite(sh.get("cos_height")),
            "roughness": _finite(report["roughness"]["fraction"]),
            "local_noise": _finite(noise[0]["std"]) if noise else None}


def check(report: dict) -> list[dict]:
    """One row per bar and aim: {name, value, bar, met, kind} (module doc)."""
    values = measured(report)
    return [{"name": b.name, "value": values[b.name], "bar": b.text, "met": b.met(values[b.name]), "kind": b.kind}
            for b in BARS]


def summary(report: dict) -> str:
    """One line: how many bars are met and which bars and aims are not, with their values."""
    rows = check(report)
    bars = [r for r in rows if r["kind"] == "bar"]
    missed = [r for r in rows if not r["met"] and (r["kind"] == "bar" or r["value"] is not None)]
    fmt = lambda r: f"{r['name']} {'–' if r['value'] is None else format(r['value'], '.3g')} ({r['kind']} {r['bar']})"
    line = f"{sum(r['met'] for r in bars)} of {len(bars)} bars met"
    return line + ("; not met: " + ", ".join(fmt(r) for r in missed) if missed else "")
