# @package hydra.callbacks
# One line at the end of a multirun: how many jobs are complete / failed / missing, and where.
sweep_summary:
  _target_: surge_bench.sweep_summary.SweepSummary
