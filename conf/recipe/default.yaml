# @package _global_
# The shipped policy's recipe (objectives/mups/learned/policy.pt): train_policy.yaml's values as they are.
