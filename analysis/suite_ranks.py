"""The suite's one ranking rule (:func:`ranks`): per cell, the entrants' mean ± std of a value, their rank,
the gap to the cell's best and BH-adjusted rank-sum p values against the best and against random search.
The BSF leaderboard (:mod:`analysis.suite`) and the recommendation ranking (:mod:`analysis.suite_recommendation`)
both rank with it, on different values."""
from __future__ import annotations

import numpy as np
import pandas as pd

from analysis import metrics, naming

FLOOR = "random_search"  # the method every other is also compared with (issue 19 §2)


def ranks(per_run: pd.DataFrame, alpha: float = metrics.ALPHA, value: str = "bsf_at_budget"
          ) -> tuple[pd.DataFrame, dict]:
    """(per cell and entrant: mean ± std of ``value``, rank, Δ to the cell's best, BH-adjusted p of
    the pair with the best and of the pair with random search; {entrant: [cells won]})."""
    rows, pairs = [], []
    data = per_run[per_run[value].notna()]
    for (cell, problem, budget), part in data.groupby(["cell", "problem", "budget"], sort=True):
        groups = {e: g[value].to_numpy(float) for e, g in part.groupby("entrant", sort=False)}
        methods = dict(zip(part["entrant"], part["method"]))
        means = pd.Series({e: float(np.mean(v)) for e, v in groups.items()})
        rank = means.rank(method="average")
        best = means.idxmin()
        for e, v in groups.items():
            rows.append(dict(cell=cell, problem=problem, budget=budget, entrant=e, method=methods[e], n=len(v),
                             mean=means[e], std=metrics.sample_std(v), rank=float(rank[e]),
                             delta=means[e] - means[best], best=e == best))
        names = list(groups)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pairs.append(dict(cell=cell, a=a, b=b, p=metrics.rank_sum_p(groups[a], groups[b])))
    table_ = pd.DataFrame(rows, columns=["cell", "problem", "budget", "entrant", "method", "n", "mean", "std", "rank",
                                         "delta", "best"])
    pairs = pd.DataFrame(pairs, columns=["cell", "a", "b", "p"])
    pairs["p_bh"] = metrics.bh_adjust(pairs["p"]) if len(pairs) else []
    p_of = {(c, a, b): q for c, a, b, q in zip(pairs["cell"], pairs["a"], pairs["b"], pairs["p_bh"])}
    p_of.update({(c, b, a): q for (c, a, b), q in list(p_of.items())})
    bests = table_[table_["best"]].set_index("cell")["entrant"]
    table_["p_bh_vs_best"] = [np.nan if best else p_of.get((c, e, bests[c]), np.nan)
                              for c, e, best in zip(table_["cell"], table_["entrant"], table_["best"])]
    floors = table_[(table_["method"] == FLOOR) & (table_["entrant"] == naming.run_label(FLOOR, ""))]
    floors = floors.set_index("cell")["entrant"]
    table_["p_bh_vs_floor"] = [p_of.get((c, e, floors[c]), np.nan) if c in floors.index else np.nan
                               for c, e in zip(table_["cell"], table_["entrant"])]
    won = {}
    for cell, part in table_.groupby("cell", sort=True):
        others = part[~part["best"]]
        if len(others) and (others["delta"] > 0).all() and (others["p_bh_vs_best"] < alpha).all():
            won.setdefault(bests[cell], []).append(cell)
    return table_, won
