"""Hop timing of policies against the clock's apex budget (objectives/mups/diagnostics/apex_budget.py).

    surge-bench-study apex-budget LABEL=CHECKPOINT.pt [LABEL=reference ...] [--designs 64] [--seed 0]
                                        [--figure FILE.png]

One 100-step rollout of ``--designs`` uniform 4-D designs per policy (a learned checkpoint, or
``reference`` for the analytic controller; the facts' start); per policy the medians over surviving
designs of touchdowns, apex over hops 2+, flight time, lift-off hip height and knee angle, then over
all hops how far each apex stays under the ballistic apex of its flight time from full extension and
the share of flights longer than the clock allows without losing a tick. Prints a Markdown table;
``--figure`` also draws every hop's (flight time, apex) against the bound, the clock's flight limits
and the apex band (PNG and PDF, the hops as CSV beside them). The metrics are gait_metrics'; this
only tabulates and draws.
"""
from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

import numpy as np

from mups_tools.study import REFERENCE
from objectives.mups import constants as C
from objectives.mups.diagnostics import gait_metrics as G
from objectives.mups.diagnostics.apex_budget import apex_budget, ballistic_apex, hops_against_budget
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import ReferencePolicy
from objectives.space import ConfigError

HEADER = ("| policy | touchdowns | apex (m) | flight (s) | lift-off height (m) | lift-off knee (rad) | "
          "apex under the bound of its flight (m) | flights over the tick limit |")


def measure(checkpoint: str, X: np.ndarray) -> tuple[dict, np.ndarray, dict]:
    """Hop metrics, every surviving design's hops (n, 2) and the budget of one policy."""
    obj = MupsObjective(policy=(ReferencePolicy.from_task if checkpoint == REFERENCE
                                else partial(LearnedPolicy.from_task, checkpoint=checkpoint)), threads=1)
    tr = obj.rollout(X)
    m = G.hop_metrics(tr)
    m["ok"] = ~tr.failed
    return m, G.survivor_hops(tr), apex_budget(obj.simulator.model)


def budget_row(label: str, m: dict, hops: np.ndarray, budget: dict) -> str:
    """One table row (module doc)."""
    ok = m["ok"]
    against = hops_against_budget(hops, budget)
    med = lambda k: float(np.nanmedian(m[k][ok])) if ok.any() else float("nan")
    under, over = against["apex_below_bound_median_m"], against["flights_over_tick_limit"]
    return (f"| {label} | {med('touchdowns'):.0f} | {med('apex'):.3f} | {med('flight_time'):.3f} | "
            f"{med('liftoff_height'):.3f} | {med('liftoff_knee'):.3f} | {under:.3f} | {over:.0%} |")


def draw(series: list[tuple[str, np.ndarray]], budget: dict, path: Path) -> None:
    """Every hop's (flight time, apex) per policy against the bound h_max + g (T/2)²/2, the clock's
    continuous and tick-limited flights and the apex band; PNG + PDF at ``path``, hops.csv beside."""
    import pandas as pd

    from analysis.style import new_figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = new_figure(width=6.4, height=4.2)
    ax = axes[0, 0]
    c, h = budget["clock"], budget["standing_height_max_m"]
    lo, hi = budget["apex_band"]
    ax.axhspan(lo, hi, color="0.9", zorder=0, label=f"apex bar {lo:.2f}–{hi:.2f} m")
    for label, hops in series:
        ax.scatter(hops[:, 0], hops[:, 1], s=6, alpha=0.35, label=label, rasterized=True)
    T = np.linspace(0.0, 0.5, 200)
    ax.plot(T, [ballistic_apex(h, t) for t in T], color="k", lw=1.2,
            label=f"bound {h:.3f} m + g(T/2)²/2 (lift-off and touchdown at full extension)")
    ax.axvline(c["flight_s"], color="k", ls=":", lw=1, label=f"clock's flight {c['flight_s']:.3f} s (continuous)")
    ax.axvline(c["flight_max_s"], color="k", ls="--", lw=1,
               label=f"longest flight losing no tick {c['flight_max_s']:.2f} s")
    ax.set(xlim=(0.1, 0.5), ylim=(0.33, 0.65), xlabel="flight time T (s)", ylabel="apex of the hop (hip height, m)")
    ax.legend(loc="upper left", fontsize=7, markerscale=3)
    for ext in ("png", "pdf"):
        fig.savefig(path.with_suffix(f".{ext}"), bbox_inches="tight")
    pd.concat([pd.DataFrame({"policy": label, "flight_s": hops[:, 0], "apex_m": hops[:, 1]}) for label, hops in series]
              ).to_csv(path.with_name(path.stem + "_hops.csv"), index=False)


def main(argv=None) -> int:
    """Tabulate (and draw) the policies given as LABEL=path or LABEL=reference (module doc)."""
    ap = argparse.ArgumentParser(prog="surge-bench-study apex-budget", description=__doc__.split("\n\n")[0])
    ap.add_argument("policies", nargs="+", help="LABEL=path/to/policy.pt or LABEL=reference")
    ap.add_argument("--designs", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", type=Path, default=None, help="also draw the hops (PNG and PDF)")
    args = ap.parse_args(argv)
    pairs = [c.split("=", 1) for c in args.policies]
    if any(len(p) != 2 for p in pairs):
        print("surge-bench-study apex-budget: policies: expected LABEL=path/to/policy.pt or LABEL=reference", file=sys.stderr)
        return 2
    if args.designs < 1:
        print(f"surge-bench-study apex-budget: --designs: must be >= 1, got {args.designs}", file=sys.stderr)
        return 2
    X = np.random.default_rng(args.seed).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (args.designs, 4))
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    series, budget = [], None
    for label, path in pairs:
        try:
            m, hops, budget = measure(path, X)
        except ConfigError as e:
            print(f"surge-bench-study apex-budget: {e}", file=sys.stderr)
            return 2
        print(budget_row(label, m, hops, budget))
        series.append((label, hops))
    if args.figure is not None:
        draw(series, budget, args.figure)
        print(f"-> {args.figure.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
