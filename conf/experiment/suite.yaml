# @package _global_
# The co-design suite (issue 19): every problem x two budgets x the paper's methods, the peers and
# the random-search floor x ten seeds, in one command (resume=true makes it safe to split):
#   python -m surge_bench -m +experiment=suite                       # 5 x 2 x 10 x 10 = 1000 runs
#   python -m surge_bench.robustness outputs/experiments/suite      # the noise floor at the optima
#   python -m analysis outputs/experiments/suite --out docs/results/suite   # suite_table.md, suite_ecdf*.png
# A new problem is one more name in `objective` below (its conf/objective/<name>.yaml); any list can
# be narrowed on the command line, e.g. objective=mups_slice generations=10 'seed=range(3)'.
# ng_de / ng_ngopt / lq_cmaes / optuna_tpe need pip install -e '.[peers]'. Optuna's GPSampler
# (optuna_gp) is not in the grid: its own time was 85-87 s per generation of 16 trials already at
# 32-48 trials (docs/optimizers.md), far beyond the other methods' G 50 runs; it runs at the small
# budget only, as its own sweep beside this one:
#   python -m surge_bench -m +experiment=suite optimizer=optuna_gp generations=10
# objective.threads stays null: each job's simulator
# gets cores // parallel jobs threads (surge_bench/resources.py), and synthetic objectives have none.
defaults:
  - override /objective: mups
generations: 50   # popsize 16, sigma0 0.2, eta0 0.1 are the optimizer configs' defaults
hydra:
  sweep:
    dir: outputs/experiments/suite/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_G${generations}_s${seed}
  sweeper:
    params:
      objective: mups,mups_slice,mups_forward,mups_payload,mups_leg   # each with its own policy (conf/objective/<name>.yaml)
      generations: 10,50   # a small budget, where a gradient should pay off most, and the paper's G 50
      optimizer: cmaes,surge,surge_nodecay,gd,guided_es,ng_de,ng_ngopt,lq_cmaes,optuna_tpe,random_search
      seed: range(10)
