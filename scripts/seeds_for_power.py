"""Seeds per cell for power >= 0.8 at an effect of one seed-std (issue 34), by simulation.

Two methods' final values ~ N(0, 1) and N(1, 1) (an effect of one seed-to-seed std), n seeds each,
two-sided Mann-Whitney (scipy.stats.mannwhitneyu, the suite's test), alpha 0.05; power = the
fraction of ``--sims`` simulated pairs with p < alpha. Prints the power per n and the smallest n
with power >= 0.8:

    python scripts/seeds_for_power.py [--sims 4000] [--seed 0]
"""
from __future__ import annotations

import argparse

import numpy as np
from scipy import stats


def power(n: int, effect: float, sims: int, rng: np.random.Generator, alpha: float = 0.05) -> float:
    """Fraction of simulated n-vs-n pairs the two-sided Mann-Whitney test tells apart at ``alpha``."""
    a = rng.standard_normal((sims, n))
    b = rng.standard_normal((sims, n)) + effect
    p = stats.mannwhitneyu(a, b, alternative="two-sided", axis=1).pvalue
    return float(np.mean(p < alpha))


def main(argv=None) -> int:
    """Print power per seed count and the smallest count reaching 0.8."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sims", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--effect", type=float, default=1.0, help="effect in seed-stds (default: 1)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    first = None
    for n in range(5, 41):
        pw = power(n, args.effect, args.sims, rng)
        print(f"n {n:2d}: power {pw:.3f}")
        if first is None and pw >= 0.8:
            first = n
        if first is not None and n >= first + 2:
            break
    print(f"seeds per cell for power >= 0.8 at effect {args.effect:g} std: {first}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
