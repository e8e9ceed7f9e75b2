# Surrogate gradient descent: torch.optim.Adam on the surrogate gradient, clip, project (facts §7.3).
_target_: optimizers.gd.GD
name: gd
lr: 0.01
grad_clip: 1.0
