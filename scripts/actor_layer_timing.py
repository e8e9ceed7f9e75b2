"""What the learned actor's hidden layers cost per control step in the C loop, and the ELU's share (issue 20).

    python scripts/actor_layer_timing.py [--steps 200000] [--checkpoint policy.pt]

Runs the three hidden layers of a shipped checkpoint (``compiled_kernels.dense_layer``, the loop the
compiled callback calls; 32 → 128 → 64 → 32 for the shipped policies) ``--steps`` times in one numba
loop on the hidden state of a recorded step, with the ELU as shipped and without it, and prints the
time per step of each and how many hidden units took the ELU's ``expm1`` branch (the negative ones).
The difference is the ELU's ``math.expm1`` calls (the C library's, which the records depend on: glibc's
expm1 is an IFUNC, a CPU-specific variant picked at load, so an inlined copy would not be a safe route to the same bits).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from objectives.mups.compiled_kernels import dense_layer
from objectives.mups.learned.checkpoint import load_actor
from objectives.mups.learned.policy import _elu, _NumpyActor


def _layers_loop(widths):
    """The three layers in a loop, with the widths and scratch offsets compiled in as constants, as
    ``compiled_kernels.learned_kernel`` compiles them (with runtime offsets numba builds a slower loop)."""
    n_in, n0, n1 = (int(v) for v in widths[:3])
    s0, s1, s2 = n_in, n_in + n0, n_in + n0 + n1

    @njit(nogil=True, cache=False)
    def loop(aux, W0, b0, W1, b1, W2, b2, elu, steps):
        for _ in range(steps):
            dense_layer(aux, 0, n_in, s0, W0, b0, elu)
            dense_layer(aux, s0, n0, s1, W1, b1, elu)
            dense_layer(aux, s1, n1, s2, W2, b2, elu)

    return loop


def main() -> None:
    """Print the per-step time of the layers with and without the ELU."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--checkpoint", default="policy.pt", help="a checkpoint shipped in objectives/mups/learned/")
    args = ap.parse_args()
    actor, _ = load_actor(args.checkpoint)
    body = [(np.ascontiguousarray(w, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64))
            for w, b in _NumpyActor(actor).body]  # as compiled_kernels.learned_kernel compiles them in
    (W0, b0), (W1, b1), (W2, b2) = body
    widths = np.array([W0.shape[0], W0.shape[1], W1.shape[1], W2.shape[1]])
    x = np.random.default_rng(0).normal(0.0, 0.5, W0.shape[0])  # an input of the frame's scale
    aux = np.zeros(int(widths.sum()))
    times = {}
    _layers = _layers_loop(widths)
    for elu in (True, False):
        aux[:widths[0]] = x
        _layers(aux, W0, b0, W1, b1, W2, b2, elu, 10)  # compile
        best = float("inf")
        for _ in range(5):
            aux[:widths[0]] = x
            t = time.perf_counter()
            _layers(aux, W0, b0, W1, b1, W2, b2, elu, args.steps)
            best = min(best, time.perf_counter() - t)
        times[elu] = 1e6 * best / args.steps
    h = x
    negative = 0
    for w, b in body:
        y = h @ w + b
        negative += int((y <= 0).sum())
        h = _elu(y)
    macs = int(sum(w.size for w, _ in body))
    print(f"{args.checkpoint}: hidden layers {' -> '.join(str(v) for v in widths)} ({macs} multiply-adds, "
          f"{8 * macs / 1024:.0f} KB of float64 weights)")
    print(f"  with the ELU {times[True]:.3f} us per step, without {times[False]:.3f} us: the ELU "
          f"{times[True] - times[False]:.3f} us ({negative} of {int(widths[1:].sum())} units negative at this input)")


if __name__ == "__main__":
    main()
