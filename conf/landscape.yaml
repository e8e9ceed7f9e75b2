# python -m surge_bench.landscape [objective=mups_slice] [grid=32]
# The true objective on a grid over a 2-D objective's box, its surrogate gradient at every grid
# point and a finite-difference gradient of the true objective -> landscape.csv.
defaults:
  - objective: mups_slice
  - _self_

seed: 0
grid: 32            # points per axis (grid x grid designs, one batched evaluation)
fd:
  method: step      # step: central difference x ± h e_i (2n extra batched evaluations)
                    # grid: central difference of the landscape itself on the grid (free, coarse)
  step: 0.02        # h, normalised units (used by method=step)
batch: 1024         # designs per evaluate call (memory bound for large grids)

hydra:
  run:
    dir: outputs/landscapes/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective}_g${grid}
