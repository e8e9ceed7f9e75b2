# Surrogate gradient descent: torch.optim.Adam on the surrogate gradient, clip, project (facts §7.3).
_target_: optimizers.gd.GD
name: gd
lr: 0.01
grad_clip: 1.0
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: GD
  colour: "#E69F00"  # Okabe–Ito, colour-blind safe
  order: 20  # rows and legends sort by it (the paper's Table II order)
