# Uniform random search in the objective's box (optimizers/random_search.py): the floor of every
# comparison (issue 19). Same budget as CMA-ES / SurGE: popsize x generations evaluations.
_target_: optimizers.random_search.RandomSearch
name: random_search
popsize: 16
display:  # how tables and figures show this method (carried into summary.json; analysis/naming.py)
  label: Random search
  colour: "#000000"  # Okabe–Ito black: the floor, drawn dotted (analysis/style.py)
  order: 90  # after every method it is the floor of
