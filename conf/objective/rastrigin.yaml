# Rastrigin: f = amplitude n + sum_i (z_i^2 - amplitude cos(2 pi z_i)), z = x - center; x* = center, f* = 0.
_target_: objectives.synthetic_objective.SyntheticObjective
name: rastrigin
landscape: rastrigin
dim: 4
lower: -2.0
upper: 2.0
x0: 0.0  # box centre, on a ridge between the global basin (z = 0) and a local one (z = -1) on every axis
center: 0.5  # optimum x*
amplitude: 10.0
surrogate:  # exact | rotated | noisy | shifted, or a list applied innermost first
  kind: exact
  angle_deg: 0.0  # rotated: angle between surrogate and true gradient
  relative_noise: 0.0  # noisy: E|noise| / |true gradient|
  shift: 0.0  # shifted: scalar or list; the surrogate minimum sits at center + shift
