# python -m mups_tools.survey [objective@slice=mups_slice] [objective@full=mups] [grid=16] [random=256] [seed=0] [repeats=5]
# The numbers of objectives/mups/NOTES.md for the objective configs runs use (any override works,
# e.g. full.cost.w_speed=1 or slice.fixed=centre).
defaults:
  - objective@slice: mups_slice   # 2-D: gridded
  - objective@full: mups          # sampled uniformly in its box
  - _self_

seed: 0             # the random designs
grid: 16            # slice grid points per axis
random: 256         # random designs of `full`
repeats: 5          # timed calls of the evaluate / floor timing (the minimum is kept)
timing: true        # time evaluate of 16 designs against the mj_step floor (1 and 2 threads)

hydra:
  job:
    name: survey   # log file name (the entry is surge_bench.cli.hydra_entry)
  run:
    dir: outputs/survey/${now:%Y-%m-%d_%H-%M-%S}
  help:
    app_name: surge-bench-survey
    header: |
      surge-bench-survey (python -m mups_tools.survey): hop success of the reference policy over a grid of the
      2-D `slice` objective and uniform random designs of the `full` one, the slice's coarse landscape and
      optimum, and the evaluate time against the mj_step floor. Prints the report and writes <run dir>/survey.md.
      Usage: surge-bench-survey [objective@slice=mups_slice] [objective@full=mups] [grid=16] [random=256] [seed=0] [timing=false] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
