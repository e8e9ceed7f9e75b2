# @package _global_
# SurGE schedule ablation on 4-D MUPS: cosine (paper), constant (w/o decay), linear x five seeds.
defaults:
  - override /objective: mups
  - override /optimizer: surge
generations: 50
objective:
  threads: 1   # the sweep runs one job per core; each job steps its batch on one thread
hydra:
  sweep:
    dir: outputs/experiments/ablation_schedule/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
  sweeper:
    params:
      optimizer.schedule: cosine,constant,linear
      seed: range(5)
