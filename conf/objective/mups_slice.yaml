# MUPS v2 2-D hardware slice (facts §4, §8): k_s and l_0 active, start (8000, 0.10); l_r and l_c
# fixed at the nominal 0.10 / 0.02 (the code, the hardware); `fixed: centre` gives the
# paper figure's range centres (0.11 / 0.03). Everything else is mups.yaml's.
defaults:
  - mups
  - _self_
name: mups_slice
active: [k_s, l_0]
x0_physical: [8000.0, 0.10]
