"""One torch thread for the small torch work that sits between MuJoCo's threaded calls.

The SRB pass (:mod:`surrogate`) and the training environment's observations (:mod:`learned.env`)
are small tensors, but an op above torch's grain (the env's 256 × 231 history) enters OpenMP's pool,
whose threads then keep spinning (OpenMP's wait policy) and take the cores from the next
``mujoco.rollout`` / ``mujoco.batch`` call. Measured on the idle 2-core machine (2026-12-24): a
16-design evaluate right after a pass 16.6 ms instead of 12.7 ms (SurGE/CMA-ES per generation 1.60 ->
1.28), the training env 52 k -> 93 k control steps/s. One thread gives the same numbers (the same
ops in the same order; element-wise conversions and these sizes do not depend on the split).
torch has no scoped setting for this, hence the few lines here.
"""
from __future__ import annotations

import contextlib

import torch


@contextlib.contextmanager
def torch_single_thread():
    """Run the enclosed torch ops (or a decorated function) on one intra-op thread, then give the
    caller's thread count back, also on an error."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
