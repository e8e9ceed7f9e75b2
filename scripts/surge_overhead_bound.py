"""What a SurGE generation must cost more than a CMA-ES one, on ``mups`` at 2 threads (issue 20's bar).

    python scripts/surge_overhead_bound.py [--repeats 30] [override ...]

A SurGE generation is a CMA-ES generation (one batched evaluate of 16 candidates) plus the surrogate
gradient at the mean (Algorithm 1): one rollout of the mean, which cannot join the batch (the shift
is applied before the candidates are sampled), and the SRB pass. Timing the three on the same objective
(best of ``--repeats``, in turns: the bench's round-robin minimum) bounds SurGE/CMA-ES from below without
any optimizer overhead: (evaluate + surrogate) / evaluate, and (evaluate + rollout) / evaluate with a free
pass; it prints the pass time a ratio of 1.15 would allow, and the pass both ways: the compiled adjoint
(``surrogate_adjoint``, the default where it applies) and the torch pass (the aten ops one pass of the mean
runs, ``torch.profiler``, and its forward alone against forward + backward). The objective is ``conf/``'s
``objective=mups`` (its default policy, as the bench), Hydra overrides after the options (e.g.
``objective/policy=reference``, which has no compiled pass).
"""
from __future__ import annotations

import argparse

import numpy as np
from hydra import compose, initialize_config_module

from mups_tools.bench import _round_robin_min
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators


def main() -> None:
    """Print the three times and the bounds."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the objective (conf/objective)")
    args = ap.parse_args()
    with initialize_config_module("surge_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=["objective=mups", "objective.threads=2", *args.overrides])
    obj = instantiate_plugin(cfg.objective, "objective", rng=generators(0)["objective"])
    x = obj.space.x0
    X = np.clip(x + np.random.default_rng(0).normal(0.0, 0.05, (16, x.size)), obj.space.lower, obj.space.upper)
    obj.surrogate(x)  # compile and warm up
    obj.evaluate(X)
    obj.rollout(x[None])
    from objectives.mups.surrogate_adjoint import supported

    keep = supported(obj.model) is None  # the rollout SurGE's surrogate makes keeps the actor's activations then
    best = _round_robin_min({"evaluate": lambda: obj.evaluate(X),
                             "rollout": lambda: obj._rollout(obj.space.check_batch(x[None]), activations=keep),
                             "surrogate": lambda: obj.surrogate(x)}, args.repeats)  # in turns, as the bench
    e16, r1, s = (1e3 * best[k] for k in ("evaluate", "rollout", "surrogate"))
    print(f"evaluate of 16 (2 threads) {e16:.2f} ms; rollout of the mean {r1:.2f} ms; surrogate (rollout + SRB pass, "
          f"{'compiled' if keep else 'torch: ' + supported(obj.model)}) {s:.2f} ms, so the pass {s - r1:.2f} ms")
    print(f"SurGE/CMA-ES >= {(e16 + s) / e16:.3f} with this surrogate; >= {(e16 + r1) / e16:.3f} with a free SRB pass; "
          f"1.15 allows a pass of {0.15 * e16 - r1:.2f} ms")
    print(_pass_anatomy(obj, x, args.repeats))


def _pass_anatomy(obj, x: np.ndarray, repeats: int) -> str:
    """The aten ops of one SRB pass of the mean and its forward / forward + backward times (best of repeats)."""
    from torch.profiler import ProfilerActivity, profile

    from objectives.mups.starts import expand
    from objectives.mups.surrogate import torch_pass
    from objectives.mups.surrogate_adjoint import adjoint_pass, supported

    X = obj.space.check_batch(x[None])
    tr = obj._rollout(X, activations=True)
    rows, _ = expand(X, obj.model.starts)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        torch_pass(obj.model, tr, rows)
    ops = sum(1 for e in prof.events() if e.name.startswith("aten::"))
    ways = {"forward": lambda: torch_pass(obj.model, tr, rows, backward=False),
            "full": lambda: torch_pass(obj.model, tr, rows)}
    if supported(obj.model) is None:
        ways["compiled"] = lambda: adjoint_pass(obj.model, tr, rows)
    best = _round_robin_min(ways, repeats)
    compiled = f"; the compiled pass {1e3 * best['compiled']:.3f} ms" if "compiled" in best else ""
    return (f"the torch pass: {ops} aten ops; forward {1e3 * best['forward']:.2f} ms, forward + backward "
            f"{1e3 * best['full']:.2f} ms (P = 1, N = {tr.action.shape[1]}){compiled}")


if __name__ == "__main__":
    main()
