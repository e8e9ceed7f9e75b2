# Guided ES (Maheswaranathan et al. 2019): antithetic ES in a subspace leaning on surrogate gradients.
_target_: optimizers.guided_es.GuidedES
name: guided_es
popsize: 16        # 8 antithetic pairs: the same evaluation budget as CMA-ES / SurGE
sigma0: 0.2
alpha: 0.5         # 1.0 = plain antithetic ES
k: 1               # number of past surrogate gradients spanning the guiding subspace
beta: 2.0
lr: 0.05
grad_clip: 1.0
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: Guided ES
  colour: "#009E73"  # Okabe–Ito, colour-blind safe
  order: 30  # rows and legends sort by it (the paper's Table II order)
