# @package _global_
# Paper Table II / Fig. 3-4: the 4-D MUPS co-design, four methods x five seeds.
#   python -m surge_bench -m +experiment=paper_table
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
      optimizer: cmaes,surge,surge_nodecay,gd
      seed: range(5)
