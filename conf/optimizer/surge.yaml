# SurGE (paper Algorithm 1): CMA-ES + covariance-preconditioned surrogate-gradient mean shift,
# cosine-annealed step eta_g (facts §7.1).
_target_: optimizers.surge.SurGE
name: surge
popsize: 16
sigma0: 0.2
eta0: 0.1
schedule: cosine        # cosine | constant | linear
decay_end_frac: 1.0     # eta_g = 0 from floor(decay_end_frac * G) on
generations: ${generations}
grad_clip: 1.0
mean_update: shift      # shift (paper) | inject (es.inject, Hansen 2011) | ask_gradf (pycma ask(gradf=...))
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: SurGE
  colour: "#D55E00"  # Okabe–Ito, colour-blind safe
  order: 50  # rows and legends sort by it (the paper's Table II order)
