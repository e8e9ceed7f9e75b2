# SurGE without decay (the paper's ablation): the same class, constant eta_g = eta0.
defaults:
  - surge
  - _self_
name: surge_nodecay
schedule: constant
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: SurGE w/o decay
  colour: "#CC79A7"  # Okabe–Ito, colour-blind safe
  order: 40  # rows and legends sort by it (the paper's Table II order)
