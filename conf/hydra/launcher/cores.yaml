# The default multirun launcher: joblib (loky processes), one worker per core of the allocation
# (SLURM_CPUS_PER_TASK under SLURM, else the CPU affinity; surge_bench/resources.py). Each job's
# simulator then gets cores // n_jobs threads (objective.threads: null), so jobs x threads <= cores.
# Swap without touching code:  hydra/launcher=submitit_local  (or submitit_slurm on a cluster).
defaults:
  - joblib

n_jobs: ${surge_bench.cores:}
