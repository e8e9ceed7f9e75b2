"""Evaluate time of 16 fresh designs for mups, mups_payload and mups_leg (interleaved, shipped policies,
one thread), and the cost of building one mups_leg design's model and start offset (docs/objectives.md,
"More MUPS problems").

    python scripts/morph_timing.py [--reps 12]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's packages, not an installed copy

import numpy as np  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402

from objectives.mups import leg  # noqa: E402
from surge_bench.run import instantiate_plugin  # noqa: E402

CONF = Path(__file__).resolve().parents[1] / "conf"


def main() -> None:
    """Print the medians (module doc)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=12)
    args = ap.parse_args()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        objs = {name: instantiate_plugin(compose("config", overrides=[f"objective={name}", "objective.threads=1"]).objective,
                                         "objective") for name in ("mups", "mups_payload", "mups_leg")}
    rng = np.random.default_rng(0)
    times = {k: [] for k in objs}
    for rep in range(args.reps):
        for k, o in objs.items():
            X = rng.uniform(o.space.lower, o.space.upper, (16, len(o.space.names)))
            t = time.perf_counter()
            o.evaluate(X)
            if rep >= 2:  # the first two: kernel compilation and warm-up
                times[k].append(time.perf_counter() - t)
    for k, v in times.items():
        print(f"{k}: evaluate(16) median {np.median(v) * 1e3:.1f} ms (q25 {np.percentile(v, 25) * 1e3:.1f}, "
              f"q75 {np.percentile(v, 75) * 1e3:.1f}, n {len(v)})")
    builder, per = objs["mups_leg"].leg_models, []
    for _ in range(10):
        rows = rng.uniform(leg.LOWER, leg.UPPER, (16, 4)) * leg.NOMINAL
        t = time.perf_counter()
        builder.models_and_offsets(rows)
        per.append((time.perf_counter() - t) / 16)
    print(f"mups_leg model + start offset per design: median {np.median(per) * 1e3:.2f} ms "
          f"(q25 {np.percentile(per, 25) * 1e3:.2f}, q75 {np.percentile(per, 75) * 1e3:.2f})")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
