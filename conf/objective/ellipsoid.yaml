# Ellipsoid: f(x) = sum_i condition^(i/(n-1)) (x_i - center_i)^2; x* = center, f* = 0.
defaults:
  - /objective_base/synthetic@_here_
  - _self_
name: ellipsoid
landscape: ellipsoid
condition: 1.0e6  # ratio of largest to smallest curvature
