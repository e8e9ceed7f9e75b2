# Optuna's TPESampler (multivariate TPE with constant liar for the running trials of a batch,
# Optuna's defaults), a peer baseline (optimizers/optuna_peer.py; needs pip install -e '.[peers]').
# popsize trials asked per generation, told together; x0 is the first trial; seeded from the run.
_target_: optimizers.optuna_peer.OptunaPeer
name: optuna_tpe
sampler: tpe
popsize: 16
display: {label: "Optuna TPE", colour: "#882255", order: 55}  # Paul Tol wine, colour-blind safe
