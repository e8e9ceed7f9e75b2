# MUPS v2 8-D leg co-design (docs/objectives.md "mups_leg", objectives/mups/leg.py): the spring's four
# parameters (facts §4) and four morphology parameters that change the MuJoCo model per design (an MjSpec
# of mups_v2.xml edited and compiled per design): shank length, foot radius, the torso weights' mass and
# their distance from the hip. The start is the 4-D start with the hardware's morphology.
defaults:
  - mups
  - override policy: learned_leg
  - _self_
name: mups_leg
parameters: leg  # the design vector: spring (the 4 of facts §4) | leg (those 4 + objectives/mups/leg.py's 4)
active: [k_s, l_0, l_r, l_c, l_shank, r_foot, m_weight, x_weight]
x0_physical: [8000.0, 0.11, 0.13, 0.02, 0.22, 0.02, 0.252, 0.30]
