# MUPS v2 with a payload on the torso (docs/objectives.md "mups_payload", objectives/mups/payload.py):
# a 0.5 kg plate (26 % of the robot's 1.95 kg) on top of the torso bar, 3 cm ahead of the hip. The
# 4-D spring design of mups; the policy observes the payload (facts §9.2's mass/CoM entries) and is
# trained over a payload range (conf/recipe/payload.yaml -> objectives/mups/learned/policy_payload.pt).
defaults:
  - mups
  - override policy: learned_payload
  - _self_
name: mups_payload
payload:  # objectives/mups/payload.py: mass in [0, 2] kg, x in [-0.325, 0.325] m, z in [0.075, 0.2] m (Torso frame)
  mass: 0.5  # kg
  x: 0.03  # m, ahead of the hip
  z: 0.075  # m, resting on the bar's top face (0.0675 m) at its half-thickness
