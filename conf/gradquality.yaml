# python -m surge_bench.gradquality [objective=mups_slice] [grid=8] [n_random=32] [step=0.02]
# Surrogate gradient vs a central finite difference of the TRUE objective, per design, per cost
# term and per path -> gradquality.csv + summary.json (medians and quartiles of every cosine).
defaults:
  - objective: mups_slice
  - _self_

seed: 0
grid: 8             # 2-D objectives: grid x grid designs over the normalised box
n_random: null      # an integer: that many designs drawn uniformly in the box with `seed` (any dimension)
step: 0.02          # FD step h, normalised units (x ± h e_i; one-sided at the box edges)
compare_steps: []   # FD step study, e.g. [0.005,0.01,0.02,0.05]: cos_h<h>, agree_h<h>, ratio_h<h> columns
batch: 1024         # designs per batched surrogate pass

overwrite: false   # true: replace an existing hydra.run.dir (default: refuse; surge_bench/run_dir.py)

hydra:
  job:
    name: gradquality   # log file name (the entry is surge_bench.cli.hydra_entry)
  callbacks:
    run_dir_guard:   # claims the run folder before Hydra writes; refuses reuse
      _target_: surge_bench.run_dir.RunDirGuard
  run:
    dir: outputs/gradquality/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective}_${surge_bench.uid:}
  help:
    app_name: surge-bench-gradquality
    header: |
      surge-bench-gradquality (python -m surge_bench.gradquality): the surrogate gradient against a central finite
      difference of the true objective, per design, per cost term and per path -> gradquality.csv and summary.json
      (medians and quartiles of every cosine) in outputs/gradquality/<time>_<objective>/.
      Usage: surge-bench-gradquality [objective=mups_slice] [grid=8 | n_random=64] [step=0.02] [compare_steps=[0.01,0.02]] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
