# @package _global_
# The suite's reference campaign (issue 34): fixed reference values f_ref per MUPS problem, run once,
# committed in docs/results/suite/references.csv, read by every suite report (a report never moves its
# targets). The suite's informed methods (CMA-ES, SurGE with and without decay, the two Nevergrad peers)
# at G 200 (3,200 evaluations: 4x the suite's largest budget) x 10 seeds on mups and 2 seeds on the
# other problems (the session's 2 shared cores), plus CMA-ES restarts with a larger population and
# step (popsize 64, sigma0 0.4, G 50, 4 seeds). GD, Guided ES and random search
# are left out: at 3,200 evaluations they are far from the best on every problem of the suite.
#   python -m surge_bench -m +experiment=suite_reference objective=mups 'seed=range(10)'
#   python -m surge_bench -m +experiment=suite_reference objective=mups_slice,mups_forward,mups_payload,mups_leg 'seed=range(2)'
#   python -m surge_bench -m +experiment=suite_reference optimizer=cmaes optimizer.popsize=64 \
#       optimizer.sigma0=0.4 generations=50 'seed=range(10,14)' budget=null
#   python -m analysis.references outputs/experiments/suite_reference --out docs/results/suite/references.csv
defaults:
  - override /objective: mups
generations: 200
hydra:
  sweep:
    dir: outputs/experiments/suite_reference/${now:%Y-%m-%d_%H-%M-%S}_${surge_bench.uid:}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.optimizer}_${hydra:runtime.choices.objective}_G${generations}_s${seed}
  sweeper:
    params:
      objective: mups,mups_slice,mups_forward,mups_payload,mups_leg
      optimizer: cmaes,surge,surge_nodecay,ng_de,ng_ngopt
      seed: range(6)
