# Flat basin: f = level (1 - exp(-|z|^2 / (2 width^2))) + bowl |z|^2, z = x - center; x* = center, f* = 0.
# From x0 the basin is out of reach of the gradient: only the faint bowl slopes the plateau.
defaults:
  - /objective_base/synthetic@_here_
  - _self_
name: flat_basin
landscape: flat_basin
level: 1.0  # plateau height above f*
width: 0.2  # basin radius (= sigma0)
bowl: 1.0e-3  # curvature of the faint bowl under the plateau; 0 makes the plateau exactly flat
