# python -m surge_bench.landscape [objective=mups_slice] [grid=32]
# The true objective on a grid over a 2-D objective's box, its surrogate gradient at every grid
# point and a finite-difference gradient of the true objective -> landscape.csv.
defaults:
  - objective: mups_slice
  - _self_

seed: 0
grid: 32            # points per axis (grid x grid designs, one batched evaluation)
fd:
  method: step      # step: central difference x ± h e_i (2n extra batched evaluations)
                    # grid: central difference of the landscape itself on the grid (free, coarse)
  step: 0.02        # h, normalised units (used by method=step)
batch: 1024         # designs per evaluate call (memory bound for large grids)

overwrite: false   # true: replace an existing hydra.run.dir (default: refuse; surge_bench/run_dir.py)

hydra:
  job:
    name: landscape   # log file name (the entry is surge_bench.cli.hydra_entry)
  callbacks:
    run_dir_guard:   # claims the run folder before Hydra writes; refuses reuse
      _target_: surge_bench.run_dir.RunDirGuard
  run:
    dir: outputs/landscapes/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective}_g${grid}_${surge_bench.uid:}
  help:
    app_name: surge-bench-landscape
    header: |
      surge-bench-landscape (python -m surge_bench.landscape): the true objective on a grid x grid mesh over a 2-D
      objective's box, its surrogate gradient and a finite-difference gradient at every point -> landscape.csv
      and summary.json in outputs/landscapes/<time>_<objective>_g<grid>/.
      Usage: surge-bench-landscape [objective=mups_slice] [grid=32] [fd.method=step|grid] [fd.step=0.02] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
