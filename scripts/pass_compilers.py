"""Can a compiled torch pass reach the SRB pass time that SurGE/CMA-ES ≤ 1.15 needs (issue 20)?

    python scripts/pass_compilers.py [--repeats 200] [--no-inductor] [override ...]

Times the surrogate's forward + backward at the mean of ``conf``'s ``objective=mups`` (its default policy,
as the bench; P = 1, N = 100, one torch thread) three ways, each best of ``--repeats`` (taking turns, as the bench):
eager (what :func:`surrogate.surrogate_pass` runs), ``torch.jit.trace`` of :func:`surrogate.pass_forward`
as a function of its two design leaves, and ``torch.compile`` (inductor) of the same function. Prints
each one's time, its compile time (the first call's, in this process: torch.compile's cache on disk
makes a second process faster) and its largest gradient difference from eager (0: the same bits, so
the same records), the graphs torch.compile splits the pass into, and whether TorchScript's CPU fuser could run (it needs LLVM). ``scripts/surge_overhead_bound.py`` gives the pass time the bar allows.
"""
from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import torch
from hydra import compose, initialize_config_module

from mups_tools.bench import _round_robin_min
from objectives.mups.starts import expand
from objectives.mups.surrogate import pass_forward
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators


def main() -> None:
    """Print the three ways' times, compile times and gradient differences."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--no-inductor", action="store_true", help="skip torch.compile (≈ 20 s to compile cold)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the objective (conf/objective)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    with initialize_config_module("surge_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=["objective=mups", "objective.threads=1", *args.overrides])
    obj = instantiate_plugin(cfg.objective, "objective", rng=generators(0)["objective"])
    X = obj.space.check_batch(obj.space.x0[None])
    tr = obj.rollout(X)
    rows, _ = expand(X, obj.model.starts)
    leaves = [torch.tensor(rows, dtype=torch.float64, requires_grad=True) for _ in range(2)]

    def loss(x_pol, x_spr):
        return pass_forward(obj.model, tr, x_pol, x_spr).objective_sum.sum()

    def grads_of(f):
        return lambda: torch.autograd.grad(f(*leaves), leaves)

    ways = {"eager": (loss, 0.0)}
    t = time.perf_counter()
    traced = torch.jit.trace(loss, tuple(leaves), check_trace=False)
    g = grads_of(traced)
    for _ in range(3):  # the profiling executor optimises after its first runs
        g()
    ways["torch.jit.trace"] = (traced, time.perf_counter() - t)
    if not args.no_inductor:
        t = time.perf_counter()
        compiled = torch.compile(loss, dynamic=False)
        grads_of(compiled)()
        ways["torch.compile (inductor)"] = (compiled, time.perf_counter() - t)
        ex = torch._dynamo.explain(loss)(*leaves)
        print(f"torch.compile traces the pass as {ex.graph_count} graphs ({ex.graph_break_count} graph breaks)")
    ref = [v.numpy().copy() for v in grads_of(loss)()]
    print(f"TorchScript's CPU fuser (NNC) needs LLVM; this torch build has it: {torch._C._llvm_enabled()}")
    print(f"surrogate pass at the mean, forward + backward (P = 1, N = {tr.action.shape[1]}, 1 torch thread, "
          f"best of {args.repeats}):")
    best = _round_robin_min({name: grads_of(f) for name, (f, _) in ways.items()}, args.repeats)  # in turns, as the bench
    for name, (f, compile_s) in ways.items():
        diff = max(float(np.abs(a.numpy() - b).max()) for a, b in zip(grads_of(f)(), ref))
        print(f"  {name:26s} {1e3 * best[name]:6.3f} ms; compile {compile_s:6.2f} s; max |grad - eager| {diff:.1e}")


if __name__ == "__main__":
    main()
