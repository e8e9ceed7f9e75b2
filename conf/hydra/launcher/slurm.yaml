# SLURM through submitit (pip install -e '.[cluster]'):
#   python -m surge_bench -m hydra/launcher=slurm hydra.launcher.partition=<p> 'seed=range(20)' ...
# One SLURM array task per job; each job's simulator uses its own allocation
# (SLURM_CPUS_PER_TASK = cpus_per_task threads; surge_bench/resources.py).
defaults:
  - submitit_slurm

partition: null          # your cluster's partition (required on most clusters)
timeout_min: 60          # wall-time limit per job, minutes (MUPS, G 50: ~1 min on one core)
cpus_per_task: 2         # simulator threads of each job
mem_gb: 4
nodes: 1
tasks_per_node: 1
array_parallelism: 64    # how many array tasks SLURM may run at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
