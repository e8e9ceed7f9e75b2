# MUPS v2 4-D co-design at a commanded forward speed (docs/objectives.md "mups_forward"): the paper's
# text objective, the height error plus a forward-speed error β (ẋ − v_des)² per step (objectives/mups/cost.py),
# with the policy of recipe=forward commanded v_des (objective/policy=learned_forward). Box, start, heat
# term and everything else are mups.yaml's.
defaults:
  - mups
  - override policy: learned_forward
  - _self_
name: mups_forward
cost:
  w_speed: 5.0  # = w_height: at the start design the two mean-square errors are alike (docs/objectives.md), so both terms count
  v_des: 0.3  # m/s, inside the policy's trained commands {0} ∪ [-0.5, -0.2] ∪ [0.2, 0.5]
