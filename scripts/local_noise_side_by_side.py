"""Local noise of both policies at both policies' best 4-D designs, side by side (issue 19 §1).

    python scripts/local_noise_side_by_side.py [--seeds 5] [--draws 64] [--big 512] [--out FILE.md]

The best designs are the first ``noise.at`` design of the committed policy reports
(``docs/results/policy_report_{reference,learned}.json``: each policy's best design over its
benchmark runs). At each design and for each policy: the std of f(x + σ ε), σ = 1e-4 (normalised
units), over ``--draws`` draws for ``--seeds`` seeds of the draws (how much one 64-draw number can
move: the reference's noise is heavy-tailed, a rare contact-timing jump dominates the std), and over
``--big`` draws (the number to quote). The measurement is ``gait_metrics.local_noise``, as in the
policy report; this script only repeats it over seeds and designs and writes one Markdown table.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from objectives.mups import constants as C  # noqa: E402
from objectives.mups.diagnostics.gait_metrics import local_noise  # noqa: E402
from objectives.mups.learned.policy import LearnedPolicy  # noqa: E402
from objectives.mups.objective import MupsObjective  # noqa: E402
from objectives.mups.policy_api import ReferencePolicy  # noqa: E402
from surge_bench.provenance import git_commit  # noqa: E402

POLICIES = {"reference": ReferencePolicy.from_task, "learned": LearnedPolicy.from_task}
SIGMA = 1e-4


def best_designs(results: Path) -> dict[str, list[float]]:
    """Each policy's best 4-D design: the first local-noise design of its committed report."""
    return {name: json.loads((results / f"policy_report_{name}.json").read_text())["local_noise"][0]["design"]
            for name in POLICIES}


def table(seeds: int, draws: int, big: int, threads: int = 2) -> str:
    """The Markdown table: one row per (policy, design)."""
    designs = best_designs(REPO / "docs" / "results")
    lines = [f"# Local noise at the optima, both policies (σ {SIGMA:g}, one start; git {git_commit()})", "",
             f"| policy | at the best design of | f | std, {draws} draws × seeds 0–{seeds - 1} | std, {big} draws | "
             f"range of f ({big} draws) |", "|---|---|---|---|---|---|"]
    for policy, factory in POLICIES.items():
        obj = MupsObjective(policy=factory, threads=threads)
        for owner, d in designs.items():
            x = np.asarray(d, float) / C.DESIGN_NOMINAL
            small = [local_noise(obj, x, SIGMA, draws, s)["std"] for s in range(seeds)]
            wide = local_noise(obj, x, SIGMA, big, 0)
            lines.append(f"| {policy} | {owner} {np.round(d, 5).tolist()} | {wide['f0']:.3f} | "
                         f"{' / '.join(f'{v:.3f}' for v in small)} | **{wide['std']:.3f}** | "
                         f"[{wide['min']:.3f}, {wide['max']:.3f}] |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Measure and print (or write) the table; 2 on a bad argument."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--big", type=int, default=512)
    ap.add_argument("--out", type=Path, default=None, help="write the table here (default: print it)")
    args = ap.parse_args(argv)
    for name in ("seeds", "draws", "big"):
        if getattr(args, name) < 1:
            print(f"local_noise_side_by_side: --{name}: must be >= 1, got {getattr(args, name)}", file=sys.stderr)
            return 2
    text = table(args.seeds, args.draws, args.big)
    if args.out:
        args.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
