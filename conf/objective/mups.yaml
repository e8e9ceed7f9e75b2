# MUPS v2 4-D co-design (facts §4, §5): k_s, l_0, l_r (= l2), l_c (= l4) in the original's
# normalised box; the start (8000, 0.11, 0.13, 0.02) puts l_c on its lower bound, as the code does.
defaults:
  - policy: learned  # objective/policy=learned (the trained design-conditioned policy, the default) | reference (the analytic controller): conf/objective/policy/
  - _self_
_target_: objectives.mups.objective.MupsObjective
_convert_: all
name: mups
active: [k_s, l_0, l_r, l_c]
fixed: nominal  # values of inactive parameters: nominal | centre | {param: physical value}
x0_physical: [8000.0, 0.11, 0.13, 0.02]
threads: null  # threads for batched stepping; null = cores // parallel jobs (surge_bench/resources.py)
n_steps: 100
fall_penalty_per_step: 10.0  # a fall after step k: cost so far + this per remaining step
diverged_penalty: 10000.0
starts:  # start-averaged objective (objectives/mups/starts.py): mean cost over `count` initial hip heights
  count: 1  # 1: the single start of the original (facts §1.6); K > 1 costs K rollouts per design
  height: 0.01  # m, the offsets are evenly spaced over [-height, +height] (used when count > 1)
cost:
  w_heat: 1.0
  w_mech: 0.0
  w_height: 5.0
  w_speed: 0.0  # the paper's speed term; the code has none
  z_des: 0.5  # m, also the policy's apex height
  v_des: 0.0  # m/s, also the policy's commanded speed
  use_log1p: true
  torque: surrogate_pd  # surrogate_pd (K_p 40, K_d 1, as the code) | sim_motor (substep mean)
  kp: 40.0
  kd: 1.0
sim:
  gains: consistent  # consistent (sim PD = objective PD, 40/1.0) | original (sim 35/1.5)
  integrator: implicitfast  # implicitfast | implicit | euler
  pitch_limit: 1.0  # rad; beyond it the robot counts as fallen
  contact_solref: null  # null: the model's contact solref (mups_v2.xml: 0.01 s, ratio 1); [timeconst, ratio] overrides every geom
  compiled: true  # the control loop in MuJoCo's C threads (objectives/mups/compiled.py); false: the Python loop
surrogate:  # SurGE / GD surrogate gradient (objectives/mups/surrogate.py, SURROGATE.md)
  srb: model  # model: mass and pitch inertia of the MjModel (1.95 kg, 0.059 kg·m²) | original: 2.5 kg, 0.05 kg·m²
  contact: sim  # sim: the simulator's foot-contact flag at the start of the step | srb: the SRB's 8 mm rule
  detail: false  # per-term gradients in SurrogateResult.info (one extra backward per term)
  compiled: true  # the hand-written compiled adjoint (objectives/mups/surrogate_adjoint.py) where it applies; false: the torch pass
