"""What the numpy tracer (objectives/mups/numpy_program.py) buys the Python loop (issue 20).

    python scripts/tracer_gain.py [--repeats 7]

Times one 16-design ``evaluate`` (1 thread, ``objective.sim.compiled=false``) of conf's ``mups`` with each
policy, once with the traced programs and once with every formula called per step (the fallback the
simulator takes when ``compile_formula`` cannot trace one), each side in its own process, in turns; checks
that both give the same fitness and prints the best of ``--repeats`` calls.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, time, warnings
import numpy as np
import objectives.mups.sim as S
mode, policy, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
if mode == "off":
    S.compile_formula = lambda *a, **k: None
warnings.simplefilter("ignore")  # the fallback warns once per formula
from hydra import compose, initialize_config_module
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators
with initialize_config_module("surge_bench.conf", version_base="1.3"):
    cfg = compose("config", overrides=["objective=mups", "objective.threads=1", "objective.sim.compiled=false",
                                       f"objective/policy={policy}"])
obj = instantiate_plugin(cfg.objective, "objective", rng=generators(1)["objective"])
X = np.random.default_rng(1).uniform(obj.space.lower, obj.space.upper, size=(16, obj.space.dim))
f = obj.evaluate(X)
best = float("inf")
for _ in range(repeats):
    t0 = time.perf_counter()
    obj.evaluate(X)
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"s": best, "f": f.tolist()}))
"""


def main() -> None:
    """Time both policies with and without the tracer (module doc)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    for policy in ("reference", "learned"):
        out = {}
        for mode in ("on", "off", "on", "off"):
            r = json.loads(subprocess.run([sys.executable, "-c", CHILD, mode, policy, str(args.repeats)],
                                          check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
            out.setdefault(mode, []).append(r)
        same = all(r["f"] == out["on"][0]["f"] for v in out.values() for r in v)
        on, off = (1e3 * min(r["s"] for r in out[m]) for m in ("on", "off"))
        print(f"{policy}: traced {on:.1f} ms, per-step calls {off:.1f} ms ({1 - on / off:.0%} less); "
              f"same fitness: {same}")


if __name__ == "__main__":
    main()
