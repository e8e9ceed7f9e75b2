# Noiseless BBOB f1-f24 (pycma's cma.bbobbenchmarks); fitness f - f_opt (0 is optimal). Value-only:
# optimizers that need a surrogate gradient raise NoSurrogateError here. See docs/objectives.md, "BBOB".
_target_: objectives.bbob.BbobObjective
name: bbob
function: 1  # 1..24
instance: 1  # >= 1, pycma's numbering
dim: 4  # >= 2
lower: -5.0  # the standard BBOB domain
upper: 5.0
x0: 0.0
