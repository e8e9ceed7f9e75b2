# Nevergrad's adaptive wizard NgIohTuned (peer baseline). Not NGOpt: for this problem NGOpt selects
# a MetaModel, which fails under numpy >= 2.4 in nevergrad 1.0.12 (facebookresearch/nevergrad#1612;
# optimizers/ng.py explains). Here NgIohTuned chains a (1+1) warm-up into CMA.
defaults:
  - nevergrad
  - _self_
name: ng_ngopt
method: NgIohTuned
display: {label: "NG NgIohTuned", colour: "#17becf", order: 51}
