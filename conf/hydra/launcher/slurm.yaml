# SLURM through submitit (pip install -e '.[cluster]'), one job array per sweep (docs/cluster.md):
#   python -m surge_bench -m hydra/launcher=slurm hydra.launcher.partition=<p> 'seed=range(20)' ...
# Hydra's submitit_slurm launcher plus a bounded wait for jobs that die without a result and, under
# resume=true, only the unfinished jobs in the array (hydra_plugins/surge_bench_slurm/_slurm_launcher.py).
# Each array task is one job with its own allocation: the simulator gets SLURM_CPUS_PER_TASK threads
# (objective.threads: null; surge_bench/resources.py), so cpus_per_task follows objective.threads when set.
defaults:
  - surge_slurm   # Hydra's submitit_slurm schema + queue_poll_s, result_grace_s (surge_bench/slurm_config.py)

partition: null          # your cluster's partition (required on most clusters)
account: null            # --account, where the cluster bills by project
qos: null
timeout_min: 60          # wall-time limit per job, minutes (MUPS, G 50: ~1 min on one core)
cpus_per_task: ${surge_bench.job_cpus:${oc.select:objective.threads,null}}  # objective.threads, else 2
mem_gb: 4                # per job (the node's RealMemory must be at least this)
nodes: 1
tasks_per_node: 1
array_parallelism: 64    # how many array tasks SLURM may run at once
setup: []                # shell lines run before the job, e.g. ["module load python/3.11", "source ~/venv/bin/activate"]
submitit_folder: ${hydra.sweep.dir}/.submitit/%j   # logs and pickles per task: .submitit/<array>_<task>/
queue_poll_s: 15         # how often squeue is asked which jobs are still queued or running
result_grace_s: 60       # after a job left the queue, how long its result file may take to appear
