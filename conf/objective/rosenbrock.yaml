# Rosenbrock: f = sum_{i<n-1} 100 (y_{i+1} - y_i^2)^2 + (1 - y_i)^2, y = x - center + 1; x* = center, f* = 0.
# center 1 (the base's): the classic Rosenbrock, optimum at 1, start at 0.
defaults:
  - /objective_base/synthetic@_here_
  - _self_
name: rosenbrock
landscape: rosenbrock
