# objective/policy=learned (the default): the paper's design-conditioned PPO policy (objectives/mups/learned/,
# trained by python -m mups_tools.train_policy). Built by the objective as factory(task).
_target_: objectives.mups.learned.policy.LearnedPolicy.from_task
_partial_: true
checkpoint: null  # its checkpoint file (null: the shipped objectives/mups/learned/policy.pt)
