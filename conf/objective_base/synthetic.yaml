# Shared base of the synthetic landscapes (conf/objective/{sphere,ellipsoid,rosenbrock,rastrigin,
# flat_basin}.yaml pull it in with `defaults: [/objective_base/synthetic@_here_, _self_]`).
# Not an objective itself: it lives outside conf/objective/ so that `objective=` cannot choose it.
_target_: objectives.synthetic_objective.SyntheticObjective
name: ???  # the objective's name (each landscape file sets it)
landscape: ???  # sphere | ellipsoid | rosenbrock | rastrigin | flat_basin (objectives/synthetic.py)
dim: 4
lower: -2.0
upper: 2.0
x0: 0.0  # box centre, 1 (= 5 sigma0 at sigma0 = 0.2) away from the optimum on every axis
center: 1.0  # optimum x*
surrogate:  # exact | rotated | noisy | shifted, or a list applied innermost first
  kind: exact
  angle_deg: 0.0  # rotated: angle between surrogate and true gradient
  relative_noise: 0.0  # noisy: E|noise| / |true gradient|
  shift: 0.0  # shifted: scalar or list; the surrogate minimum sits at center + shift
