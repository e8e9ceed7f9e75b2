# python -m mups_tools.train_policy [overrides]   (docs: README "Learned policy")
# Trains the paper's design-conditioned policy (facts §9) on the objective's simulator: a DAgger warm
# start from the reference controller, then PPO fine-tuning (rsl-rl-lib). Writes progress.csv,
# TensorBoard events, checkpoints/ and policy.pt into the run directory.
defaults:
  - _self_
  - recipe: default       # a named recipe (conf/recipe/): default (the shipped policy.pt) | forward (policy_forward.pt) | payload (policy_payload.pt) | leg (policy_leg.pt)

seed: 0
envs: 256                 # parallel environments (the paper: 4096, the code: 1024)
episode_length: 300       # control steps (6 s; the original: 1000 = 20 s)
threads: 1                # simulator threads
torch_threads: 1          # one torch thread was faster than two for these network sizes
init_policy: null         # a co-design checkpoint (policy*.pt) to start PPO from, skipping the warm start
resume: null              # a training checkpoint (checkpoints/model_<it>.pt) to continue PPO from

commands:                 # velocity commands (objectives/mups/learned/commands.py, facts §9.5)
  mode: zero              # zero: all 0 (the co-design task, the shipped policy) | paper: v_x ~ U[v_min, v_max],
                          # |v_x| < deadband -> 0, zeroed with zero_probability, drawn at resets and every resample_s
  v_min: -0.5             # m/s
  v_max: 0.5              # m/s
  deadband: 0.2           # m/s
  zero_probability: 0.2
  resample_s: 10.0        # s (episodes here last episode_length · 0.02 = 6 s, so only resets draw)

reward:
  height_kernel: code     # code: exp(−(z − 0.5)² / 0.25) (facts §9.7) | paper: exp(−|z − 0.5| / 0.25²) (Table III)
  scales: {}              # ablations only: {term: scale} replacing the facts' §9.7 scales (rewards.SCALES), e.g. {feet_contact_forces: -1.0}

expert:                   # the warm start's teacher: the reference controller (objectives/mups/policy.py)
  stance_spring_compensation: 0.6   # share of the spring torque the teacher's stance law cancels (1 = all)

dagger:
  iterations: 40          # 0 skips the warm start
  steps: 60               # control steps per env per iteration
  expert_until: 20        # the teacher acts with probability 1 − it / expert_until (then the student alone)
  action_noise: 0.1       # Gaussian noise on the executed action (state coverage)
  updates: 300            # Adam minibatch steps per iteration on all data so far
  batch_size: 2048
  lr: 1.0e-3

ppo:
  iterations: 50          # 0 skips PPO (the shipped policy: 50; longer runs trade design dependence and
                          # smoothness for the clock's contact schedule, README "Learned policy")
  steps_per_env: 24       # as the original
  epochs: 5
  mini_batches: 4
  lr: 2.0e-4              # fixed schedule, as the original
  gamma: 0.99
  lam: 0.95
  clip: 0.2
  entropy_coef: 0.01
  value_coef: 1.0
  max_grad_norm: 1.0
  init_std: 0.3           # after the warm start (the original starts at 1.0 from scratch)
  critic_warmup: 10       # iterations that train the critic only (actor frozen) after the warm start
  bc:                     # a pull towards the teacher after each PPO update (0: pure PPO)
    coef: 0.0             # Adam steps on ‖μ(s) − a_teacher(s)‖² at ppo.lr × coef, at PPO iteration 0
    final_coef: 0.0       # ... decaying linearly to this
    decay_iterations: 0   # over these iterations (0: constant coef)
    updates: 20           # Adam steps per iteration on the iteration's visited states
    batch_size: 1024

checkpoint_every: 10      # PPO iterations between checkpoints (model_<it>.pt and the co-design policy_<it>.pt)
eval_designs: 32          # uniform 4-D designs for the end-of-training check (100-step co-design rollouts)

hydra:
  run:
    dir: outputs/train_policy/${now:%Y-%m-%d_%H-%M-%S}_s${seed}_${surge_bench.uid:}
  job:
    name: train_policy
  help:
    app_name: surge-bench-train-policy
    header: |
      surge-bench-train-policy (python -m mups_tools.train_policy): train the paper's design-conditioned policy
      (facts §9) on the objective's simulator: DAgger warm start from the reference controller, then PPO
      (rsl-rl-lib, pip install -e '.[train]'). Writes progress.csv, tb/ (TensorBoard), checkpoints/ (model_<it>.pt
      to resume, policy_<it>.pt to evaluate: surge-bench-study checkpoints), policy_warm_start.pt and policy.pt
      into outputs/train_policy/<time>_s<seed>/. The defaults reproduce the shipped policy (≈ 3 min on 2 cores).
      Recipes (conf/recipe/): recipe=default (the shipped objectives/mups/learned/policy.pt) | recipe=forward
      (mups_forward's policy_forward.pt: the original's velocity commands, facts §9.5) | recipe=payload
      (mups_payload's policy_payload.pt: a torso payload per env) | recipe=leg (mups_leg's policy_leg.pt: the 8-D box).
      Usage: surge-bench-train-policy [recipe=forward] [envs=256] [ppo.iterations=200] [init_policy=<policy.pt>] [resume=<checkpoint>] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
