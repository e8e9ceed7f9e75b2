# @package _global_
# The co-design suite (issues 19, 34): every problem x two budgets in objective evaluations x the
# paper's methods, the peers and the random-search floor x ten seeds, in one command (resume=true
# makes it safe to split):
#   python -m surge_bench -m +experiment=suite                       # 5 x 2 x 8 x 10 = 800 runs
#   python -m surge_bench.robustness outputs/experiments/suite      # the noise floor at the optima
#   python -m analysis outputs/experiments/suite --out docs/results/suite   # suite_table.md, suite_ecdf*.png
# A new problem is one more name in `objective` below (its conf/objective/<name>.yaml); any list can
# be narrowed on the command line, e.g. objective=mups_slice budget=160 'seed=range(3)'.
# A budget B gives each method the whole generations that fit (surge_bench/budget.py): at popsize 16
# CMA-ES / random search / Nevergrad 16 evaluations per generation (B 160: G 10, B 800: G 50),
# SurGE / Guided ES 17 with the surrogate rollout (G 9 / 47), GD 1 (160 / 800 steps).
# ng_de / ng_ngopt need pip install -e '.[peers]'. objective.threads stays null: each job's simulator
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
      optimizer: cmaes,surge,surge_nodecay,gd,guided_es,ng_de,ng_ngopt,random_search
      seed: range(10)
