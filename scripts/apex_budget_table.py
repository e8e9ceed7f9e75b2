"""Hop timing of co-design checkpoints against the clock's apex budget (objectives/mups/apex_budget.py).

    python scripts/apex_budget_table.py LABEL=CHECKPOINT.pt [LABEL=CHECKPOINT.pt ...] [--designs 64] [--seed 0]

One 100-step rollout of ``--designs`` uniform 4-D designs per checkpoint (the learned policy, the
facts' start); per checkpoint the medians over surviving designs of touchdowns, apex over hops 2+, flight
time, lift-off hip height and knee angle, then over all hops how far each apex stays under the ballistic
apex of its flight time from full extension and the share of flights longer than the clock allows
without losing a tick. Prints a Markdown table. The metrics are gait_metrics'; this only tabulates.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from objectives.mups import constants as C
from objectives.mups import gait_metrics as G
from objectives.mups.apex_budget import apex_budget, hops_against_budget
from objectives.mups.objective import MupsObjective
from objectives.space import ConfigError

HEADER = ("| checkpoint | touchdowns | apex (m) | flight (s) | lift-off height (m) | lift-off knee (rad) | "
          "apex under the bound of its flight (m) | flights over the tick limit |")


def budget_row(label: str, checkpoint: str, X: np.ndarray) -> str:
    """One table row (module doc) for one checkpoint."""
    obj = MupsObjective(policy="learned", policy_checkpoint=checkpoint, threads=1)
    tr = obj.rollout(X)
    m, ok = G.hop_metrics(tr), ~tr.failed
    b = apex_budget(obj.simulator.model)
    hops = [r for r, alive in zip(G.flight_apexes(tr), ok) if alive and r.size]
    against = hops_against_budget(np.concatenate(hops) if hops else np.zeros((0, 2)), b)
    med = lambda k: float(np.nanmedian(m[k][ok])) if ok.any() else float("nan")
    under, over = against["apex_below_bound_median_m"], against["flights_over_tick_limit"]
    return (f"| {label} | {med('touchdowns'):.0f} | {med('apex'):.3f} | {med('flight_time'):.3f} | "
            f"{med('liftoff_height'):.3f} | {med('liftoff_knee'):.3f} | {under:.3f} | {over:.0%} |")


def main(argv=None) -> int:
    """Tabulate the checkpoints given as LABEL=path (module doc)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", nargs="+", help="LABEL=path/to/policy.pt")
    ap.add_argument("--designs", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    pairs = [c.split("=", 1) for c in args.checkpoints]
    if any(len(p) != 2 for p in pairs):
        print("apex_budget_table: checkpoints: expected LABEL=path/to/policy.pt", file=sys.stderr)
        return 2
    X = np.random.default_rng(args.seed).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (args.designs, 4))
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    for label, path in pairs:
        try:
            print(budget_row(label, path, X))
        except ConfigError as e:
            print(f"apex_budget_table: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
