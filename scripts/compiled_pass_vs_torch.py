"""The compiled surrogate pass against the torch pass on random designs, and what each costs (issue 20).

    python scripts/compiled_pass_vs_torch.py [--designs 16] [--seed 1] [--repeats 200] [override ...]

On ``conf``'s ``objective=mups`` (its default policy; Hydra overrides after the options, e.g.
``objective=mups_forward``), one thread: the largest relative difference between
:func:`surrogate_adjoint.adjoint_pass` and :func:`surrogate.torch_pass` over ``--designs`` uniform random designs
(the first is x0) in the value, each path's gradient (per design, relative to that design's largest component)
and the per-term totals; then, for the mean x0 alone (P = 1), the best of ``--repeats`` (each way alone, warm) of the compiled pass
with the activations its rollout kept, without them (the pass recomputes them), and the torch pass.
"""
from __future__ import annotations

import argparse

import numpy as np
from hydra import compose, initialize_config_module

from mups_tools.bench import _round_robin_min
from objectives.mups.surrogate import torch_pass
from objectives.mups.surrogate_adjoint import adjoint_pass, supported
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(b).max(axis=-1, keepdims=True), 1e-300)
    return float(np.max(np.abs(a - b) / scale))


def main() -> None:
    """Print the differences and the three times."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides (conf/config.yaml)")
    args = ap.parse_args()
    with initialize_config_module("surge_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=["objective=mups", "objective.threads=1", *args.overrides])
    obj = instantiate_plugin(cfg.objective, "objective", rng=generators(0)["objective"])
    reason = supported(obj.model)
    if reason is not None:
        raise SystemExit(f"compiled_pass_vs_torch: this objective runs the torch pass ({reason})")
    X = np.random.default_rng(args.seed).uniform(obj.space.lower, obj.space.upper, (args.designs, obj.space.dim))
    X[0] = obj.space.x0
    X = obj.space.check_batch(X)
    tr = obj._rollout(X, activations=True)
    fast, ref = adjoint_pass(obj.model, tr, X), torch_pass(obj.model, tr, X)
    print(f"{args.designs} designs ({int(tr.fell.sum())} fall): largest relative difference, compiled vs torch: "
          f"value {_relative(fast.values[:, None], ref.values[:, None]):.2g}, "
          + ", ".join(f"{p} path {_relative(fast.grad_paths[p], ref.grad_paths[p]):.2g}" for p in ("spring", "policy"))
          + ", terms " + ", ".join(f"{k} {_relative(fast.terms[k][:, None], v[:, None]):.2g}" for k, v in ref.terms.items()
                                   if np.any(v != 0)))
    x = X[:1]
    kept, plain = obj._rollout(x, activations=True), obj.rollout(x)
    times = {"compiled, activations kept": lambda: adjoint_pass(obj.model, kept, x),
             "compiled, activations recomputed": lambda: adjoint_pass(obj.model, plain, x),
             "torch": lambda: torch_pass(obj.model, plain, x)}
    for f in times.values():
        f()
    best = {k: _round_robin_min({k: f}, args.repeats)[k] for k, f in times.items()}  # each alone: its warm cost
    print("the pass of x0 (P = 1), best of %d: " % args.repeats
          + ", ".join(f"{k} {1e3 * t:.3f} ms" for k, t in best.items()))


if __name__ == "__main__":
    main()
