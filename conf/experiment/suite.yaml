# @package _global_
# The co-design suite (issues 19, 34, 35): every problem x two budgets in objective evaluations x the
# paper's methods, the peers and the random-search floor, in two commands (resume=true makes each
# safe to split). The small budget takes 20 seeds, the number a two-sided Mann-Whitney test needs for
# power 0.8 at an effect of one seed-std (docs/analysis.md); the large one 10:
#   python -m surge_bench -m +experiment=suite budget=160 'seed=range(20)'   # 5 x 10 x 20 = 1000 runs
#   python -m surge_bench -m +experiment=suite budget=800                    # 5 x 10 x 10 = 500 runs
#   python -m surge_bench.robustness outputs/experiments/suite --tolerance 0.01   # recommendations scored
#   python -m analysis outputs/experiments/suite --out docs/results/suite   # suite_table.md, suite_ecdf*.png
# A new problem is one more name in `objective` below (its conf/objective/<name>.yaml); any list can
# be narrowed on the command line, e.g. objective=mups_slice budget=160 'seed=range(3)'.
# A budget B gives each method the whole generations that fit (surge_bench/budget.py): at popsize 16
# CMA-ES / random search / Nevergrad / Optuna 16 evaluations per generation (B 160: G 10,
# B 800: G 50), SurGE / Guided ES 17 with the surrogate rollout (G 9 / 47), GD 1 (160 / 800 steps);
# lq-CMA-ES 1 to 16 true evaluations per generation: it runs until the next one could overrun B.
# ng_de / ng_ngopt / lq_cmaes / optuna_tpe need pip install -e '.[peers]'. Optuna's GPSampler
# (optuna_gp) is not in the grid: its own time per generation of 16 trials is 14-16 s already at
# 16-48 trials, growing with the trials (docs/optimizers.md), beyond the other methods' whole runs; run it alone:
#   python -m surge_bench -m +experiment=suite optimizer=optuna_gp budget=160
# objective.threads stays null: each job's simulator
# gets cores // parallel jobs threads (surge_bench/resources.py), and synthetic objectives have none.
defaults:
  - override /objective: mups
# popsize 16, sigma0 0.2, eta0 0.1 are the optimizer configs' defaults; the paper's own tables
# (+experiment=paper_table) keep its protocol, G 50 generations
hydra:
  sweep:
    dir: outputs/experiments/suite/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_B${budget}_s${seed}
  sweeper:
    params:
      objective: mups,mups_slice,mups_forward,mups_payload,mups_leg   # each with its own policy (conf/objective/<name>.yaml)
      budget: 160,800   # objective evaluations: a small budget, where a gradient should pay off most, and
                        # the paper's G 50 of CMA-ES (50 x 16)
      optimizer: cmaes,surge,surge_nodecay,gd,guided_es,ng_de,ng_ngopt,lq_cmaes,optuna_tpe,random_search
      seed: range(10)
