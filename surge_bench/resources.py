"""CPU budget of a job: cores it may use, parallel jobs beside it, simulator threads per job.

Rule: (jobs running at once) × (simulator threads per job) ≤ cores. Cores are the allocation,
not the node: ``SLURM_CPUS_PER_TASK`` under SLURM, else the process's CPU affinity (which also
honours taskset / cgroup cpusets). Registered as OmegaConf resolvers so configs can say
``n_jobs: ${surge_bench.cores:}`` (conf/hydra/launcher/cores.yaml).
"""
from __future__ import annotations

import os

from omegaconf import OmegaConf


def cores() -> int:
    """CPU cores this process may use (SLURM allocation first)."""
    slurm = os.environ.get("SLURM_CPUS_PER_TASK", "").strip()
    if slurm.isdigit() and int(slurm) > 0:
        return int(slurm)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def parallel_jobs(launcher: dict | None) -> int:
    """How many jobs of a sweep run at once on this allocation, from the launcher config.

    joblib: its ``n_jobs`` (negative: cores + 1 + n_jobs, joblib's rule); submitit / SLURM: each
    job has its own allocation, so 1; basic (serial) or a single run: 1."""
    launcher = launcher or {}
    target = str(launcher.get("_target_", ""))
    if "joblib" in target.lower():
        n = launcher.get("n_jobs", -1)
        n = int(n) if isinstance(n, int) or str(n).lstrip("-").isdigit() else -1
        return max(1, n if n > 0 else cores() + 1 + n)
    return 1


def simulator_threads(jobs: int = 1) -> int:
    """Default simulator threads for one of ``jobs`` parallel jobs: never oversubscribes."""
    return max(1, cores() // max(1, int(jobs)))


def register_resolvers() -> None:
    """Register the ``surge_bench.cores`` resolver with OmegaConf (once)."""
    if not OmegaConf.has_resolver("surge_bench.cores"):
        OmegaConf.register_new_resolver("surge_bench.cores", cores)
