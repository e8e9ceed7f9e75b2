# Sphere: f(x) = |x - center|^2; x* = center, f* = 0. See docs/objectives.md, "Synthetic landscapes".
defaults:
  - /objective_base/synthetic@_here_
  - _self_
name: sphere
landscape: sphere
