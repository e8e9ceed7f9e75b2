# Nevergrad's CMA (pycma inside nevergrad's parametrization and bounds): a second CMA-ES for reference.
defaults:
  - nevergrad
  - _self_
name: ng_cma
method: CMA
display: {label: "NG CMA", colour: "#bcbd22", order: 52}
