# @package _global_
# Paper Table II / Fig. 3-4: the 4-D MUPS co-design, the paper's four methods, two Nevergrad
# peers (ng_de = TwoPointsDE, ng_ngopt = NgIohTuned), lq-CMA-ES (pycma's learned surrogate) and
# Optuna's TPE (optuna_tpe; the peers need pip install -e '.[peers]') x ten seeds.
# Not optuna_gp: Optuna's GPSampler took 14-16 s of its own per generation of 16 trials already at
# 16-48 trials here, growing with the trials (docs/optimizers.md), so one G 50 run costs >= 12 min of
# its own where another method's run takes seconds; run it at the small budget on its own:
#   python -m surge_bench -m +experiment=paper_table optimizer=optuna_gp generations=10
#   python -m surge_bench -m +experiment=paper_table
#   python -m surge_bench.robustness outputs/experiments/paper_table     # robust score of each best design
#   python -m analysis outputs/experiments/paper_table --out docs/results/paper_table
defaults:
  - override /objective: mups
generations: 50   # popsize 16, sigma0 0.2, eta0 0.1 are the optimizer configs' defaults
objective:
  threads: 1   # the sweep runs one job per core; each job steps its batch on one thread
hydra:
  sweep:
    dir: outputs/experiments/paper_table/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
  sweeper:
    params:
      optimizer: cmaes,surge,surge_nodecay,gd,ng_de,ng_ngopt,lq_cmaes,optuna_tpe
      seed: range(10)
