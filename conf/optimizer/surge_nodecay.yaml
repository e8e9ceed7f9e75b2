# SurGE without decay (the paper's ablation): the same class, constant eta_g = eta0.
defaults:
  - surge
  - _self_
name: surge_nodecay
schedule: constant
