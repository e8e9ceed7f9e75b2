# Ellipsoid: f(x) = sum_i condition^(i/(n-1)) (x_i - center_i)^2; x* = center, f* = 0.
_target_: objectives.synthetic_objective.SyntheticObjective
name: ellipsoid
landscape: ellipsoid
dim: 4
lower: -2.0
upper: 2.0
x0: 0.0  # box centre, 1 (= 5 sigma0 at sigma0 = 0.2) away from the optimum on every axis
center: 1.0  # optimum x*
condition: 1.0e6  # ratio of largest to smallest curvature
surrogate:  # exact | rotated | noisy | shifted, or a list applied innermost first
  kind: exact
  angle_deg: 0.0  # rotated: angle between surrogate and true gradient
  relative_noise: 0.0  # noisy: E|noise| / |true gradient|
  shift: 0.0  # shifted: scalar or list; the surrogate minimum sits at center + shift
