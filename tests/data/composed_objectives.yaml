# `python -m surge_bench --cfg job objective=<name>`'s objective node as composed by commit 91cae34,
# before the objective configs were made to compose (mups_slice from mups, the synthetic
# landscapes from conf/objective_base/synthetic.yaml). tests/test_conf.py checks that the
# composed configs still equal these (key order aside).
# Since then the MUPS nodes gained `policy`, `sim.compiled` and `sim.contact_solref: null`, `policy_checkpoint` (issues 8, 9, 12);
# issue 22 made `policy`, `policy_params`, `policy_checkpoint` the group objective/policy (default: reference);
# issue 19 made the learned policy the default; issue 19 §2 added mups_forward (its node as first composed).
sphere:
  _target_: objectives.synthetic_objective.SyntheticObjective
  name: sphere
  landscape: sphere
  dim: 4
  lower: -2.0
  upper: 2.0
  x0: 0.0
  center: 1.0
  surrogate:
    kind: exact
    angle_deg: 0.0
    relative_noise: 0.0
    shift: 0.0
ellipsoid:
  _target_: objectives.synthetic_objective.SyntheticObjective
  name: ellipsoid
  landscape: ellipsoid
  dim: 4
  lower: -2.0
  upper: 2.0
  x0: 0.0
  center: 1.0
  condition: 1000000.0
  surrogate:
    kind: exact
    angle_deg: 0.0
    relative_noise: 0.0
    shift: 0.0
rosenbrock:
  _target_: objectives.synthetic_objective.SyntheticObjective
  name: rosenbrock
  landscape: rosenbrock
  dim: 4
  lower: -2.0
  upper: 2.0
  x0: 0.0
  center: 1.0
  surrogate:
    kind: exact
    angle_deg: 0.0
    relative_noise: 0.0
    shift: 0.0
rastrigin:
  _target_: objectives.synthetic_objective.SyntheticObjective
  name: rastrigin
  landscape: rastrigin
  dim: 4
  lower: -2.0
  upper: 2.0
  x0: 0.0
  center: 0.5
  amplitude: 10.0
  surrogate:
    kind: exact
    angle_deg: 0.0
    relative_noise: 0.0
    shift: 0.0
flat_basin:
  _target_: objectives.synthetic_objective.SyntheticObjective
  name: flat_basin
  landscape: flat_basin
  dim: 4
  lower: -2.0
  upper: 2.0
  x0: 0.0
  center: 1.0
  level: 1.0
  width: 0.2
  bowl: 0.001
  surrogate:
    kind: exact
    angle_deg: 0.0
    relative_noise: 0.0
    shift: 0.0
bbob:
  _target_: objectives.bbob.BbobObjective
  name: bbob
  function: 1
  instance: 1
  dim: 4
  lower: -5.0
  upper: 5.0
  x0: 0.0
mups:
  _target_: objectives.mups.objective.MupsObjective
  _convert_: all
  name: mups
  active:
  - k_s
  - l_0
  - l_r
  - l_c
  fixed: nominal
  x0_physical:
  - 8000.0
  - 0.11
  - 0.13
  - 0.02
  threads: null
  n_steps: 100
  fall_penalty_per_step: 10.0
  diverged_penalty: 10000.0
  starts:
    count: 1
    height: 0.01
  cost:
    w_heat: 1.0
    w_mech: 0.0
    w_height: 5.0
    w_speed: 0.0
    z_des: 0.5
    v_des: 0.0
    use_log1p: true
    torque: surrogate_pd
    kp: 40.0
    kd: 1.0
  sim:
    gains: consistent
    integrator: implicitfast
    pitch_limit: 1.0
    contact_solref: null
    compiled: true
  policy:
    _target_: objectives.mups.learned.policy.LearnedPolicy.from_task
    _partial_: true
    checkpoint: null
  surrogate:
    srb: model
    contact: sim
    detail: false
    compiled: true
mups_slice:
  _target_: objectives.mups.objective.MupsObjective
  _convert_: all
  name: mups_slice
  active:
  - k_s
  - l_0
  fixed: nominal
  x0_physical:
  - 8000.0
  - 0.1
  threads: null
  n_steps: 100
  fall_penalty_per_step: 10.0
  diverged_penalty: 10000.0
  starts:
    count: 1
    height: 0.01
  cost:
    w_heat: 1.0
    w_mech: 0.0
    w_height: 5.0
    w_speed: 0.0
    z_des: 0.5
    v_des: 0.0
    use_log1p: true
    torque: surrogate_pd
    kp: 40.0
    kd: 1.0
  sim:
    gains: consistent
    integrator: implicitfast
    pitch_limit: 1.0
    contact_solref: null
    compiled: true
  policy:
    _target_: objectives.mups.learned.policy.LearnedPolicy.from_task
    _partial_: true
    checkpoint: null
  surrogate:
    srb: model
    contact: sim
    detail: false
    compiled: true
mups_forward:
  policy:
    _target_: objectives.mups.learned.policy.LearnedPolicy.from_task
    _partial_: true
    checkpoint: policy_forward.pt
  _target_: objectives.mups.objective.MupsObjective
  _convert_: all
  name: mups_forward
  active:
  - k_s
  - l_0
  - l_r
  - l_c
  fixed: nominal
  x0_physical:
  - 8000.0
  - 0.11
  - 0.13
  - 0.02
  threads: null
  n_steps: 100
  fall_penalty_per_step: 10.0
  diverged_penalty: 10000.0
  starts:
    count: 1
    height: 0.01
  cost:
    w_heat: 1.0
    w_mech: 0.0
    w_height: 5.0
    w_speed: 2.5
    z_des: 0.5
    v_des: 0.3
    use_log1p: true
    torque: surrogate_pd
    kp: 40.0
    kd: 1.0
  sim:
    gains: consistent
    integrator: implicitfast
    pitch_limit: 1.0
    contact_solref: null
    compiled: true
  surrogate:
    srb: model
    contact: sim
    detail: false
    compiled: true
mups_payload:
  policy:
    _target_: objectives.mups.learned.policy.LearnedPolicy.from_task
    _partial_: true
    checkpoint: policy_payload.pt
  _target_: objectives.mups.objective.MupsObjective
  _convert_: all
  name: mups_payload
  active:
  - k_s
  - l_0
  - l_r
  - l_c
  fixed: nominal
  x0_physical:
  - 8000.0
  - 0.11
  - 0.13
  - 0.02
  threads: null
  n_steps: 100
  fall_penalty_per_step: 10.0
  diverged_penalty: 10000.0
  starts:
    count: 1
    height: 0.01
  cost:
    w_heat: 1.0
    w_mech: 0.0
    w_height: 5.0
    w_speed: 0.0
    z_des: 0.5
    v_des: 0.0
    use_log1p: true
    torque: surrogate_pd
    kp: 40.0
    kd: 1.0
  sim:
    gains: consistent
    integrator: implicitfast
    pitch_limit: 1.0
    contact_solref: null
    compiled: true
  surrogate:
    srb: model
    contact: sim
    detail: false
    compiled: true
  payload:
    mass: 0.5
    x: 0.03
    z: 0.075
mups_leg:
  policy:
    _target_: objectives.mups.learned.policy.LearnedPolicy.from_task
    _partial_: true
    checkpoint: policy_leg.pt
  _target_: objectives.mups.objective.MupsObjective
  _convert_: all
  name: mups_leg
  active:
  - k_s
  - l_0
  - l_r
  - l_c
  - l_shank
  - r_foot
  - m_weight
  - x_weight
  fixed: nominal
  x0_physical:
  - 8000.0
  - 0.11
  - 0.13
  - 0.02
  - 0.22
  - 0.02
  - 0.252
  - 0.3
  threads: null
  n_steps: 100
  fall_penalty_per_step: 10.0
  diverged_penalty: 10000.0
  starts:
    count: 1
    height: 0.01
  cost:
    w_heat: 1.0
    w_mech: 0.0
    w_height: 5.0
    w_speed: 0.0
    z_des: 0.5
    v_des: 0.0
    use_log1p: true
    torque: surrogate_pd
    kp: 40.0
    kd: 1.0
  sim:
    gains: consistent
    integrator: implicitfast
    pitch_limit: 1.0
    contact_solref: null
    compiled: true
  surrogate:
    srb: model
    contact: sim
    detail: false
    compiled: true
  parameters: leg
