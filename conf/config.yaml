# surge-bench main config. Override anything on the command line, e.g.
#   python -m surge_bench optimizer=surge objective=rosenbrock seed=3
#   python -m surge_bench -m optimizer=cmaes,surge 'seed=range(5)'
defaults:
  - optimizer: surge
  - objective: mups
  - override hydra/launcher: cores
  - override hydra/job_logging: surge_bench
  - override hydra/callbacks: default   # the sweep summary line; hydra/callbacks=mlflow adds MLflow
  - _self_

seed: 0            # any integer >= 0 (0 is valid: seeding goes through numpy SeedSequence)
generations: 50    # G
budget: null       # objective evaluations (every candidate + every surrogate rollout); an integer
                   # replaces generations by the whole generations that fit (surge_bench/budget.py)

resume: false      # true: reuse an existing run / sweep folder, skipping jobs already complete with the
                   # same config (summary.json config_hash) and rerunning incomplete, failed, interrupted ones
overwrite: false   # true: replace an existing run / sweep folder (default: refuse, nothing is touched)

record:
  gradient_check: false   # per generation: surrogate gradient vs FD of the true objective at the mean
                          # (costs 2n extra evaluations + 1 surrogate call; gc_* columns; not counted)
  gradient_check_step: 0.02   # FD step, normalised units

hydra:
  run:
    # the random ${surge_bench.uid:} token keeps two runs started in the same second apart
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_s${seed}_${surge_bench.uid:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_s${seed}
  callbacks:
    run_dir_guard:   # claims the folder before Hydra writes; refuses reuse; one line at a sweep's end
      _target_: surge_bench.run_dir.RunDirGuard
  job:
    name: surge_bench   # log file name (the module is __main__); --help text: hydra.help below
  help:
    app_name: surge-bench
    header: |
      surge-bench (python -m surge_bench): one optimisation run (an optimizer on an objective for `generations`
      generations) or, with -m, a sweep; records generations.csv, population.csv and summary.json into
      outputs/runs/<time>_<optimizer>_<objective>_s<seed>/ (sweeps: outputs/multirun/<time>/...).
      Usage: surge-bench [optimizer=surge] [objective=mups] [seed=0] [generations=50] [key=value ...]
             surge-bench -m optimizer=cmaes,surge objective=rosenbrock 'seed=range(5)'
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
