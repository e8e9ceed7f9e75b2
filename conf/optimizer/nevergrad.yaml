# Any Nevergrad optimizer as a peer baseline (optimizers/ng.py; needs pip install -e '.[peers]').
#   python -m surge_bench optimizer=nevergrad optimizer.method=TwoPointsDE
# popsize candidates are asked per generation and told after one batched evaluation;
# budget = popsize x generations; seeded from the run's generator.
_target_: optimizers.ng.Nevergrad
name: nevergrad
method: TwoPointsDE        # any name of nevergrad.optimizers.registry
popsize: 16                # num_workers: candidates per generation
sigma0: 0.2                # nevergrad's mutation scale in normalised units; null = nevergrad's default, (upper - lower)/6 per axis
generations: ${generations}
display: {label: "Nevergrad", colour: "#7f7f7f", order: 60}
