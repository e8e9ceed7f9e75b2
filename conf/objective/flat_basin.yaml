# Flat basin: f = level (1 - exp(-|z|^2 / (2 width^2))) + bowl |z|^2, z = x - center; x* = center, f* = 0.
# From x0 the basin is out of reach of the gradient: only the faint bowl slopes the plateau.
_target_: objectives.synthetic_objective.SyntheticObjective
name: flat_basin
landscape: flat_basin
dim: 4
lower: -2.0
upper: 2.0
x0: 0.0  # box centre, 1 (= 5 sigma0 at sigma0 = 0.2) away from the optimum on every axis
center: 1.0  # optimum x*
level: 1.0  # plateau height above f*
width: 0.2  # basin radius (= sigma0)
bowl: 1.0e-3  # curvature of the faint bowl under the plateau; 0 makes the plateau exactly flat
surrogate:  # exact | rotated | noisy | shifted, or a list applied innermost first
  kind: exact
  angle_deg: 0.0  # rotated: angle between surrogate and true gradient
  relative_noise: 0.0  # noisy: E|noise| / |true gradient|
  shift: 0.0  # shifted: scalar or list; the surrogate minimum sits at center + shift
