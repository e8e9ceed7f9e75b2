# Rastrigin: f = amplitude n + sum_i (z_i^2 - amplitude cos(2 pi z_i)), z = x - center; x* = center, f* = 0.
# x0 = 0 (the base's) sits on a ridge between the global basin (z = 0) and a local one (z = -1) on every axis.
defaults:
  - /objective_base/synthetic@_here_
  - _self_
name: rastrigin
landscape: rastrigin
center: 0.5  # optimum x*
amplitude: 10.0
