# @package _global_
# The five optimizers on synthetic landscapes under increasing surrogate bias: the surrogate
# gradient is the true one rotated by angle_deg (0 = exact, 90 = orthogonal, no descent signal).
#   python -m surge_bench -m +experiment=synthetic_bias
defaults:
  - override /objective: sphere
generations: 50
objective:
  surrogate:
    kind: rotated
hydra:
  sweep:
    dir: outputs/experiments/synthetic_bias/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
  sweeper:
    params:
      objective: sphere,rosenbrock,flat_basin
      objective.surrogate.angle_deg: 0,30,60,90
      optimizer: cmaes,surge,surge_nodecay,gd,guided_es
      seed: range(5)
