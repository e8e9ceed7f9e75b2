# @package _global_
# python -m mups_tools.train_policy recipe=payload
# mups_payload's policy (objectives/mups/learned/policy_payload.pt, docs/objectives.md "mups_payload"): every env
# carries its own torso payload (objectives/mups/payload.py), drawn once per env from this range, and observes it in
# the privileged vector's mass/CoM entries (facts §9.2); designs, rewards and everything else as the default recipe.
payload:
  mass: [0.0, 1.0]   # kg: from none to half the robot's mass; the problem's 0.5 kg in the middle
  x: [-0.05, 0.05]   # m, along the torso bar around the hip (the problem's +0.03 inside)
  z: 0.075           # m, on the bar's top face
