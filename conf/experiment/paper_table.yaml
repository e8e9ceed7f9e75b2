# @package _global_
# Paper Table II / Fig. 3-4: the 4-D MUPS co-design, the paper's four methods and two Nevergrad
# peers (ng_de = TwoPointsDE, ng_ngopt = NgIohTuned; needs pip install -e '.[peers]') x ten seeds.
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
      optimizer: cmaes,surge,surge_nodecay,gd,ng_de,ng_ngopt
      seed: range(10)
