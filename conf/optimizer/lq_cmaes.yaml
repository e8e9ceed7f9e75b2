# lq-CMA-ES (Hansen 2019): CMA-ES with pycma's learned linear-quadratic surrogate, which evaluates
# only part of each population on the true objective (optimizers/lq_cmaes.py). Same x0, sigma0,
# bounds and popsize as cmaes; pycma's surrogate settings unchanged.
_target_: optimizers.lq_cmaes.LQCMAES
name: lq_cmaes
popsize: 16
sigma0: 0.2
display:
  label: lq-CMA-ES
  colour: "#56B4E9"  # Okabe–Ito sky blue (CMA-ES is Okabe–Ito blue), colour-blind safe
  order: 53  # after the paper methods and the Nevergrad peers
