# @package _global_
# python -m mups_tools.train_policy recipe=leg
# mups_leg's policy (objectives/mups/learned/policy_leg.pt, docs/objectives.md "mups_leg"): designs drawn from the
# 8-D box of mups_leg at every reset (the spring's 4, facts §4, and objectives/mups/leg.py's 4), each env stepping
# its own design's MjModel (an MjSpec compile per reset); the privileged vector carries the 4 normalised morphology
# parameters after the design (13 + 4 inputs to the encoder). Everything else is the default recipe's.
leg: true
