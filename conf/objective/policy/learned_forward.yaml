# objective/policy=learned_forward (mups_forward's default): the learned policy of recipe=forward
# (python -m mups_tools.train_policy recipe=forward; docs/policies.md "The forward recipe"), trained on the
# original's velocity commands (facts §9.5) and commanded the objective's cost.v_des, which must lie in
# its trained set {0} ∪ [-0.5, -0.2] ∪ [0.2, 0.5] m/s. Built by the objective as factory(task).
_target_: objectives.mups.learned.policy.LearnedPolicy.from_task
_partial_: true
checkpoint: policy_forward.pt  # shipped next to objectives/mups/learned/policy.pt (checkpoint.resolve)
