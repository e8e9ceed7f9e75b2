# python -m mups_tools.policy_report [objective/policy=learned] [overrides]
# How a MUPS policy hops and how much the design shapes its gait (objectives/mups/diagnostics/gait_metrics.py,
# docs/policies.md "Measuring how much the design shapes the gait"): survival, hopping, one-step leakage, gait vs spring,
# surrogate height signal, roughness and local noise -> report.json + report.md in the run dir.
defaults:
  - objective: mups
  - _self_

seed: 0
random_designs: 256       # uniform 4-D designs for survival and hopping
slice_grid: 16            # n x n mups_slice grid for survival
lhs_designs: 48           # Latin hypercube for leakage and gait-vs-spring
leakage_states: 40        # stance and flight states each (8 were too few: gait_metrics' doc)
roughness_grid: 32        # n x n mups_slice grid for roughness
roughness_threshold: 0.5
gradquality_grid: 16      # n x n mups_slice grid for the surrogate height signal (0 skips it)
noise:
  sigma: 1.0e-4           # normalised units
  samples: 64
  at: []                  # physical 4-D designs [[k_s, l_0, l_r, l_c], ...] (e.g. an optimum); [] skips it

overwrite: false   # true: replace an existing hydra.run.dir (default: refuse; surge_bench/run_dir.py)
allow_dirty: false # true: write under docs/results/ from a dirty checkout (default: refuse; surge_bench/committed_results.py)

hydra:
  callbacks:
    committed_results:   # a run folder under docs/results/ needs a clean checkout (allow_dirty above)
      _target_: surge_bench.committed_results.CommittedResultsGuard
    run_dir_guard:   # claims the run folder before Hydra writes; refuses reuse
      _target_: surge_bench.run_dir.RunDirGuard
  run:
    dir: outputs/policy_report/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective/policy}_${surge_bench.uid:}
  job:
    name: policy_report
  help:
    app_name: surge-bench-policy-report
    header: |
      surge-bench-policy-report (python -m mups_tools.policy_report): how a MUPS policy hops and how much the
      design shapes its gait (survival, hopping, one-step leakage, gait vs spring, surrogate height signal,
      roughness, local noise) -> report.json and report.md in outputs/policy_report/<time>_<policy>/.
      Usage: surge-bench-policy-report [objective/policy=learned] [objective.policy.checkpoint=<file>] ['noise.at=[[k_s,l_0,l_r,l_c]]'] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
