# objective/policy=reference: the design-aware analytic controller of
# objectives/mups/policy.py. Its settings are fields of objectives.mups.policy.PolicyParams, over the
# task settings the objective passes in (apex height cost.z_des, speed cost.v_des, the simulator's PD
# gains), e.g. +objective.policy.pitch_kp=8 . Built by the objective as factory(task).
_target_: objectives.mups.policy_api.ReferencePolicy.from_task
_partial_: true
