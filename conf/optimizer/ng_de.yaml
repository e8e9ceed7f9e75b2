# Nevergrad TwoPointsDE: differential evolution with two-points crossover (peer baseline).
defaults:
  - nevergrad
  - _self_
name: ng_de
method: TwoPointsDE
display: {label: "NG TwoPointsDE", colour: "#8c564b", order: 50}
