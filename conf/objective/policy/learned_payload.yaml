# objective/policy=learned_payload (mups_payload's default): the learned policy trained over a payload
# range (python -m mups_tools.train_policy recipe=payload), shipped as objectives/mups/learned/policy_payload.pt.
_target_: objectives.mups.learned.policy.LearnedPolicy.from_task
_partial_: true
checkpoint: policy_payload.pt  # a bare name: the checkpoint shipped next to policy.pt
