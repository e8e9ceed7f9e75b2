# python -m mups_tools.bench [objective=mups] [repeats=9] [threads=N] [optimizer@method=surge] [optimizer@baseline=cmaes]
# Times the problem a run solves: the objective config below (any override of a run works here,
# e.g. objective=mups_slice or objective.n_steps=50) and, for the optimizers, its x0.
defaults:
  - objective: mups
  - optimizer@baseline: cmaes   # the per-generation comparison: method vs baseline
  - optimizer@method: surge
  - _self_

seed: 1             # designs uniform in the objective's box (seed 1: the survey's timing set) and the optimizers' seed
repeats: 9          # timed rounds per measurement (the minimum is kept; floor and evaluate take turns in each round)
threads: null       # threads of the multi-thread measurements (null: all cores)
designs: 16         # designs of one generation
large: 256          # designs of the throughput batch
generations: 30     # generations of the method-vs-baseline comparison (also SurGE's schedule length; 10 gave 1.28-1.50, 30 steadies the median)
breakdown: true     # time the parts of one single-thread evaluate
policies: true      # also time floor and 1-thread evaluate with every policy of conf/objective/policy/, side by side
compared_policies: [reference, learned]  # the policies of conf/objective/policy/ that `policies` and `c_floor` time (the
                    # problem-specific checkpoints learned_forward, learned_payload, learned_leg belong to their problems)
policy_targets:     # single-thread evaluate / floor target of a policy (a policy not listed: 1.25)
  reference: 1.25
  learned: 1.5      # the learned-policy issue's bar
c_floor: true       # evaluate / C floor (mujoco.rollout replaying the applied controls), both policies, 1 and 2 threads
env: true           # control steps/s of the training environment (env_envs envs x env_steps steps, `threads` threads)
env_envs: 256       # the training's envs (conf/train_policy.yaml)
env_steps: 50
out: null           # JSON file (null: <run dir>/bench.json)

hydra:
  job:
    name: bench   # log file name (the entry is surge_bench.cli.hydra_entry)
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective}
  help:
    app_name: surge-bench-bench
    header: |
      surge-bench-bench (python -m mups_tools.bench): time of the MUPS objective's evaluate against the
      single-thread mj_step floor (1 thread and all cores), throughput on a large batch, a breakdown of one
      evaluate, and a method against a baseline per generation from the objective's x0. Prints a table and
      writes <run dir>/bench.json (run dir: outputs/bench/<time>_<objective>).
      Usage: surge-bench-bench [objective=mups|mups_slice] [repeats=9] [threads=2] [optimizer@method=surge] [optimizer@baseline=cmaes] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
