# CMA-ES baseline (pycma), facts §7.2.
_target_: optimizers.cmaes.CMAES
name: cmaes
popsize: 16
sigma0: 0.2
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: CMA-ES
  colour: "#0072B2"  # Okabe–Ito, colour-blind safe
  order: 10  # rows and legends sort by it (the paper's Table II order)
