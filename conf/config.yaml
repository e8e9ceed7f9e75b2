# surge-bench main config. Override anything on the command line, e.g.
#   python -m surge_bench optimizer=surge objective=rosenbrock seed=3
#   python -m surge_bench -m optimizer=cmaes,surge 'seed=range(5)'
defaults:
  - optimizer: surge
  - objective: mups
  - override hydra/launcher: cores
  - _self_

seed: 0            # any integer >= 0 (0 is valid: seeding goes through numpy SeedSequence)
generations: 50    # G

record:
  gradient_check: false   # per generation: surrogate gradient vs FD of the true objective at the mean
                          # (costs 2n extra evaluations + 1 surrogate call; gc_* columns; not counted)
  gradient_check_step: 0.02   # FD step, normalised units

hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_s${seed}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_s${seed}
  job:
    name: surge_bench   # log file name and --help title (the module is __main__)
