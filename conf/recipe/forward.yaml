# @package _global_
# python -m mups_tools.train_policy recipe=forward: mups_forward's policy
# (objectives/mups/learned/policy_forward.pt, docs/policies.md "The forward recipe"): the original's
# training command distribution (facts §9.5: v_x ~ U[-0.5, 0.5] m/s, |v_x| < 0.2 -> 0, 20 % zeroed),
# observed in the frame and rewarded by tracking_lin_vel (facts §9.7); the DAgger teacher hops at each
# env's commanded speed (objectives/mups/learned/env.py); 100 PPO iterations instead of 50 (measured on
# one seed-0 run's checkpoints, docs/policies.md: at 50 the policy reached 0.16 m/s of the commanded 0.3 at
# the start design and 92 % of 64 random designs survived at 0.3 m/s; at 100, 0.27 m/s and 100 %; at
# 150 the command 0 was tracked better but 0.3 m/s worse, 0.20 m/s). Everything else is the default recipe's.
commands:
  mode: paper
ppo:
  iterations: 100
