# Bayesian optimization with Optuna's GPSampler (Gaussian process, log EI; q-batch log EI for the
# trials of a batch still running), a peer baseline (optimizers/optuna_peer.py; needs
# pip install -e '.[peers]'). popsize trials asked per generation, told together; x0 is the first
# trial; seeded from the run's generator. Its own time grows with the trials (time_update_s).
_target_: optimizers.optuna_peer.OptunaPeer
name: optuna_gp
sampler: gp
popsize: 16
display: {label: "Optuna GP", colour: "#332288", order: 54}  # Paul Tol indigo, colour-blind safe
