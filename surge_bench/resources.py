"""CPU budget of a job: cores it may use, parallel jobs beside it, simulator threads per job.

Rule: (jobs running at once) × (simulator threads per job) ≤ cores. Cores are the allocation,
not the node: ``SLURM_CPUS_PER_TASK`` under SLURM, else the process's CPU affinity (which also
honours taskset / cgroup cpusets). Registered as OmegaConf resolvers so configs can say
``n_jobs: ${surge_bench.cores:}`` (conf/hydra/launcher/cores.yaml) and ask SLURM for as many CPUs
per job as the simulator will use (``cpus_per_task: ${surge_bench.job_cpus:...}``, slurm.yaml).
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


#: CPUs per SLURM job when objective.threads is unset (or the objective has no simulator threads)
DEFAULT_JOB_CPUS = 2


def job_cpus(threads=None) -> int:
    """CPUs to ask SLURM for per job: ``objective.threads`` when set, else :data:`DEFAULT_JOB_CPUS`
    (the job then runs ``SLURM_CPUS_PER_TASK`` = that many simulator threads, :func:`cores`)."""
    ok = isinstance(threads, int) and not isinstance(threads, bool) and threads >= 1
    return threads if ok else DEFAULT_JOB_CPUS  # a bad value is objective.threads' own error, in the job


def slurm_job() -> dict | None:
    """The SLURM job this process runs in (job id, array job and task, node), or None outside SLURM."""
    env = os.environ
    if not env.get("SLURM_JOB_ID"):
        return None
    array, task = env.get("SLURM_ARRAY_JOB_ID"), env.get("SLURM_ARRAY_TASK_ID")
    return {"job_id": f"{array}_{task}" if array and task else env["SLURM_JOB_ID"], "node": env.get("SLURMD_NODENAME"),
            "cpus_per_task": env.get("SLURM_CPUS_PER_TASK")}


def register_resolvers() -> None:
    """Register the ``surge_bench.cores`` and ``surge_bench.job_cpus`` resolvers with OmegaConf (once)."""
    if not OmegaConf.has_resolver("surge_bench.cores"):
        OmegaConf.register_new_resolver("surge_bench.cores", cores)
    if not OmegaConf.has_resolver("surge_bench.job_cpus"):
        OmegaConf.register_new_resolver("surge_bench.job_cpus", job_cpus)
