"""What the learned actor costs per control step in the C loop, and the ELU's share (issue 20).

    python scripts/actor_layer_timing.py [--repeats 20] [--kernel-only]

Records the shipped learned policy's (``objective/policy=learned`` on ``mups``) actor inputs of one 16-design evaluate (``mups_tools.bench.bench_designs``, seed 1, 1 thread;
the compiled kernel run on the recorded states, which reproduces the recorded actions bit for bit), then
times in one numba loop over those inputs (best of 7 rounds of ``--repeats`` passes):

- the whole kernel step (frame, the three hidden layers, the output layer), as the callback calls it;
- the three hidden layers (``formulas.actor.dense_layer``, 32 -> 128 -> 64 -> 32) with the ELU the kernel
  uses in this process (``formulas.actor.elu_mode``: the inlined ``expm1_nonpositive`` where it returns the C
  library's ``expm1`` bit for bit, else the C library's calls) and without it.

It prints the time per step of each and how many hidden units are not > 0 on average (the units whose ELU
is expm1). ``--kernel-only`` times the kernel step alone, using nothing but the policy's
compiled kernel (``objectives.mups.acceleration.compiled_kernel``; before issue 32 the policy's own
``compiled_kernel()``), so it also runs on older trees of the project (their kernels had other layer
loops): ``git worktree add /tmp/base <commit> && cd /tmp/base && PYTHONPATH=. python
<this checkout>/scripts/actor_layer_timing.py --kernel-only``. The difference of the last two is the ELU.
"""
from __future__ import annotations

import argparse
import time

import hydra.utils
import numpy as np
from numba import njit

from mups_tools import bench
from objectives.mups.formulas.actor import elu as _elu
from objectives.mups.learned.networks import LATENT_SIZE
from objectives.mups.objective import MupsObjective
from objectives.mups.starts import expand


def _kernel_of(pol):
    """The policy's CompiledKernel: the simulator's registry (this tree) or the policy's own method (older trees)."""
    try:
        from objectives.mups import acceleration
    except ImportError:  # a tree before issue 32: the kernel was a Policy method
        return pol.compiled_kernel()
    return acceleration.compiled_kernel(pol)


def _numpy_actor(pol):
    """The learned policy's numpy actor (``numpy_actor``; ``_np`` on trees before issue 32)."""
    return getattr(pol, "numpy_actor", None) or pol._np


def _recorded_inputs():
    """(actor inputs (steps, n_in), policy, kernel-step timer) of a 16-design evaluate."""
    node = bench.policy_configs(["learned"])["learned"]
    obj = MupsObjective(threads=1, policy=hydra.utils.instantiate(node))
    X = bench.bench_designs(obj.space, 16, 1)
    design, heights = expand(obj.model.physical(obj.space.check_batch(X)), obj.model.starts)
    pol = obj.model.policy
    rec, _ = obj.simulator.compiled_records(design, pol, obj.n_steps, heights)
    kernel = _kernel_of(pol)
    action = kernel.build()
    aux, clock = kernel.aux(design), kernel.step(obj.n_steps)
    q, v, x, a = rec["q"], rec["v"], rec["x"], rec["a"]
    n_in = _numpy_actor(pol).body[0][0].shape[0]

    @njit(nogil=True)
    def steps(q, v, x, a, design, aux, clock, out, inputs, repeats):
        for _ in range(repeats):
            for p in range(a.shape[0]):
                last = np.zeros(2)
                for k in range(a.shape[1]):
                    if k > 0:
                        last[0], last[1] = a[p, k - 1, 0], a[p, k - 1, 1]
                    action(q[p, k], v[p, k], x[p, k], design[p], aux[p], clock[k], last, out[p, k])
                    inputs[p, k] = aux[p, LATENT_SIZE:LATENT_SIZE + n_in]

    out, inputs = np.zeros(a.shape), np.zeros(a.shape[:2] + (n_in,))
    steps(q, v, x, a, design, aux, clock, out, inputs, 1)
    if not np.array_equal(np.clip(out, -6.0, 6.0), a):
        raise SystemExit("the kernel on the recorded states does not reproduce the recorded actions")
    return inputs.reshape(-1, n_in), pol, lambda r: steps(q, v, x, a, design, aux, clock, out, inputs, r)


def _layers_loop(widths):
    """The three layers over a table of inputs, widths and scratch offsets compiled in as constants, as
    ``formulas.actor.learned_kernel`` compiles them (with runtime offsets numba builds a slower loop)."""
    from objectives.mups.formulas.actor import dense_layer  # here: --kernel-only runs on trees without it

    n_in, n0, n1, n2 = (int(v) for v in widths)
    s0, s1, s2 = n_in, n_in + n0, n_in + n0 + n1
    s_neg = s2 + n2

    @njit(nogil=True, cache=False)
    def loop(buf, W0, b0, W1, b1, W2, b2, elu, xs, repeats):
        for _ in range(repeats):
            for s in range(xs.shape[0]):
                buf[:n_in] = xs[s]
                dense_layer(buf, 0, n_in, s0, W0, b0, elu, s_neg)
                dense_layer(buf, s0, n0, s1, W1, b1, elu, s_neg)
                dense_layer(buf, s1, n1, s2, W2, b2, elu, s_neg)

    return loop, s_neg + 3 * max(n0, n1, n2)


def _best(fn, repeats: int, steps: int) -> float:
    """Best of 7 rounds of fn(repeats), in µs per step."""
    fn(1)
    best = float("inf")
    for _ in range(7):
        t = time.perf_counter()
        fn(repeats)
        best = min(best, time.perf_counter() - t)
    return 1e6 * best / (repeats * steps)


def main() -> None:
    """Print the per-step time of the kernel step and of the layers with and without the ELU."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--kernel-only", action="store_true", help="time the kernel step alone (any tree of the project)")
    args = ap.parse_args()
    xs, pol, kernel_steps = _recorded_inputs()
    if args.kernel_only:
        print(f"{pol.source}: kernel step {_best(kernel_steps, args.repeats, xs.shape[0]):.3f} us "
              f"({xs.shape[0]} recorded steps)")
        return
    from objectives.mups.formulas.actor import weight_storage

    body = [(weight_storage(w), np.ascontiguousarray(b, dtype=np.float64)) for w, b in _numpy_actor(pol).body]
    (W0, b0), (W1, b1), (W2, b2) = body
    widths = (W0.shape[0], W0.shape[1], W1.shape[1], W2.shape[1])
    loop, width = _layers_loop(widths)
    buf = np.zeros(width)
    n = xs.shape[0]
    kernel_us = _best(kernel_steps, args.repeats, n)
    from objectives.mups.formulas.actor import ELU_NONE, elu_mode

    mode = elu_mode()  # the ELU the kernel uses in this process (the inlined expm1 where it matches libm)
    times = {elu: _best(lambda r, elu=elu: loop(buf, W0, b0, W1, b1, W2, b2, elu, xs, r), args.repeats, n)
             for elu in (mode, ELU_NONE)}
    h, negative = xs, 0
    for w, b in _numpy_actor(pol).body:
        y = h @ w + b
        negative += (y <= 0).sum(axis=1)
        h = _elu(y)
    macs = int(sum(w.size for w, _ in body))
    print(f"{pol.source}: hidden layers {' -> '.join(str(v) for v in widths)} ({macs} multiply-adds, "
          f"{sum(w.nbytes for w, _ in body) / 1024:.0f} KB of weights as stored), {n} recorded steps")
    how = "inlined expm1" if mode != 1 else "the C library's expm1"
    print(f"  kernel step {kernel_us:.3f} us; hidden layers with the ELU ({how}) {times[mode]:.3f} us, without "
          f"{times[ELU_NONE]:.3f} us: the ELU {times[mode] - times[ELU_NONE]:.3f} us "
          f"({negative.mean():.1f} of {sum(widths[1:])} units not > 0 per step)")


if __name__ == "__main__":
    main()
