# Defaults of python -m surge_bench.robustness (and of the robust columns of python -m analysis):
# f at K Gaussian perturbations of each run's best design, std sigma in normalised units.
k: 32          # perturbations per run (K + 1 evaluations with the re-evaluated best design)
sigma: 1.0e-4  # perturbation std, normalised units (x = d / nominal)
seed: 0        # seed of the perturbations; the same draws for every run (common random numbers)
batch: 512     # designs per evaluate call (runs sharing an objective config are batched together)
# The recommendation scores (python -m surge_bench.robustness DIRS --tolerance 0.01: recommendation.json):
draws: 32           # K perturbation draws per design under the tolerance (>= 32; the same draws for every run)
heldout_starts: 8   # held-out start states per design (objectives with start states: MUPS); 0: none
