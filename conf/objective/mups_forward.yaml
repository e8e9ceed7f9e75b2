# MUPS v2 4-D co-design at a commanded forward speed (docs/objectives.md "mups_forward"): the paper's
# text objective, the height error plus a forward-speed error β (ẋ − v_des)² per step (objectives/mups/formulas/cost.py),
# with the policy of recipe=forward commanded v_des (objective/policy=learned_forward). Box, start, heat
# term and everything else are mups.yaml's.
defaults:
  - mups
  - override policy: learned_forward
  - _self_
name: mups_forward
cost:
  w_speed: 2.5  # half of w_height: at 5 random search matched CMA-ES at G 50 (p 0.29); at 2.5 p 0.0010 / 0.0073 over two seed sets (docs/objectives.md)
  v_des: 0.3  # m/s, inside the policy's trained commands {0} ∪ [-0.5, -0.2] ∪ [0.2, 0.5]
