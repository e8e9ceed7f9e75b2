# @package _global_
# SurGE step-size ablation on 4-D MUPS: eta0 in {0.03, 0.1, 0.3} x five seeds.
defaults:
  - override /objective: mups
  - override /optimizer: surge
generations: 50
objective:
  threads: 1   # the sweep runs one job per core; each job steps its batch on one thread
hydra:
  sweep:
    dir: outputs/experiments/ablation_eta0/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
  sweeper:
    params:
      optimizer.eta0: 0.03,0.1,0.3
      seed: range(5)
