# objective/policy=learned_leg (mups_leg's default): the learned policy trained over mups_leg's 8-D box, its
# privileged vector extended by the 4 normalised morphology parameters (python -m mups_tools.train_policy
# recipe=leg), shipped as objectives/mups/learned/policy_leg.pt.
_target_: objectives.mups.learned.policy.LearnedPolicy.from_task
_partial_: true
checkpoint: policy_leg.pt  # a bare name: the checkpoint shipped next to policy.pt
