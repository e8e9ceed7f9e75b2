# The default multirun launcher: joblib (loky processes), one worker per core.
# Swap without touching code:  hydra/launcher=submitit_local  (or submitit_slurm on a cluster).
defaults:
  - joblib

n_jobs: -1        # joblib: -1 = as many workers as cores
verbose: 10       # joblib's progress: "Done k out of N | elapsed: ... remaining: ..." (stderr)
pre_dispatch: all # hand every job to joblib at once, so it knows N and can estimate "remaining"
