# The default multirun launcher: joblib (loky processes), one worker per core of the allocation
# (SLURM_CPUS_PER_TASK under SLURM, else the CPU affinity; surge_bench/resources.py). Each job's
# simulator then gets cores // n_jobs threads (objective.threads: null), so jobs x threads <= cores.
# Swap without touching code:  hydra/launcher=submitit_local  (or submitit_slurm on a cluster).
defaults:
  - joblib

n_jobs: ${surge_bench.cores:}  # as many workers as the allocation's cores (surge_bench/resources.py)
verbose: 10       # joblib's progress: "Done k out of N | elapsed: ... remaining: ..." (stderr)
pre_dispatch: all # hand every job to joblib at once, so it knows N and can estimate "remaining"
