# @package _global_
# python -m mups_tools.train_policy recipe=forward: mups_forward's policy
# (objectives/mups/learned/policy_forward.pt, docs/policies.md "The forward recipe"): the original's
# training command distribution (facts §9.5: v_x ~ U[-0.5, 0.5] m/s, |v_x| < 0.2 -> 0, 20 % zeroed),
# observed in the frame and rewarded by tracking_lin_vel (facts §9.7); the DAgger teacher hops at each
# env's commanded speed (objectives/mups/learned/env.py). Everything else is the default recipe's.
commands:
  mode: paper
