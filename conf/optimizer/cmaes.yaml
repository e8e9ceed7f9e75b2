# CMA-ES baseline (pycma), facts §7.2.
_target_: optimizers.cmaes.CMAES
name: cmaes
popsize: 16
sigma0: 0.2
