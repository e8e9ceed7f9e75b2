"""evaluate / C floor at 1 thread in CPU time of the calling thread, for both policies.

    python scripts/c_floor_cpu.py [--designs 16] [--repeats 15]

On a shared, loaded machine the wall-time ratios of ``python -m mups_tools.bench`` swing with other
people's jobs; with one thread ``mujoco.rollout`` runs on the calling thread, so ``time.thread_time``
measures the work itself. Same designs (``bench.bench_designs``, seed 1), floor and evaluate in turns,
minimum over the repeats (``bench.c_floor_runner``: the C floor replaying the applied controls).
"""
from __future__ import annotations

import argparse
import time

import hydra.utils

from mups_tools import bench
from objectives.mups.objective import MupsObjective


def main() -> None:
    """Print evaluate, C floor and their ratio (CPU time, 1 thread) for each policy."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    for policy, node in bench.policy_configs(["reference", "learned"]).items():  # conf/bench.yaml's compared_policies
        obj = MupsObjective(threads=1, policy=hydra.utils.instantiate(node))
        X = bench.bench_designs(obj.space, args.designs, 1)
        obj.evaluate(X)
        fns = {"floor": bench.c_floor_runner(obj, X), "evaluate": lambda obj=obj: obj.evaluate(X)}
        best = {k: float("inf") for k in fns}
        for _ in range(args.repeats):
            for k, fn in fns.items():
                start = time.thread_time()
                fn()
                best[k] = min(best[k], time.thread_time() - start)
        print(f"{policy}: evaluate {1e3 * best['evaluate']:.1f} ms, C floor {1e3 * best['floor']:.1f} ms "
              f"(CPU time, 1 thread), ratio {best['evaluate'] / best['floor']:.3f}")


if __name__ == "__main__":
    main()
