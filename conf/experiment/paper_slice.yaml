# @package _global_
# Paper Fig. 1 and the hardware sweep: CMA-ES and SurGE on the 2-D (k_s, l_0) slice, G = 20.
# The landscape it is drawn on comes from the landscape entry:
#   python -m surge_bench -m +experiment=paper_slice
#   python -m surge_bench.landscape objective=mups_slice grid=32 hydra.run.dir=outputs/experiments/paper_slice/landscape
#   python -m analysis outputs/experiments/paper_slice --out docs/results/paper_slice
defaults:
  - override /objective: mups_slice
generations: 20
objective:
  threads: 1   # the sweep runs one job per core; each job steps its batch on one thread
hydra:
  sweep:
    dir: outputs/experiments/paper_slice/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
  sweeper:
    params:
      optimizer: cmaes,surge
      seed: range(10)
