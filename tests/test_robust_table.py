"""The robust-score table shows a deterministic method's spread as exactly 0, as the main table does."""
from __future__ import annotations

import pandas as pd

from analysis import metrics, table


def test_identical_values_show_std_zero_in_the_robust_table():
    # 10 seeds of a deterministic method: pandas' std of ten 15.78 is 1.9e-15, not 0
    ids = [f"gd{i}" for i in range(10)] + [f"cma{i}" for i in range(10)]
    runs = pd.DataFrame({"run_id": ids, "objective": "mups", "problem": "mups", "variant": "",
                         "method": ["gd"] * 10 + ["cmaes"] * 10, "label": ["GD"] * 10 + ["CMA-ES"] * 10})
    bsf = [15.78] * 10 + [14.3 + 0.01 * i for i in range(10)]
    finals = pd.DataFrame({"run_id": ids, "final_bsf": bsf})
    robust = pd.DataFrame({"run_id": ids, "robust_raw": bsf, "robust_mean": [15.85] * 10 + bsf[10:],
                           "robust_std": 0.1, "robust_worst": 16.0, "robust_k": 32, "robust_sigma": 1e-4,
                           "robust_raw_matches_record": True})
    assert pd.Series([15.78] * 10).std(ddof=1) != 0  # the round-off the table must not show
    s = metrics.robust_summary(runs, finals, robust).set_index("method")
    assert s.loc["gd", "bsf_std"] == 0.0 and s.loc["gd", "robust_std"] == 0.0
    assert s.loc["cmaes", "bsf_std"] > 0
    md = table.robust_to_markdown(s.reset_index(), "mups")
    gd_row = next(line for line in md.splitlines() if line.startswith("| GD |"))
    assert "15.78 ± 0 |" in gd_row and "15.85 ± 0 |" in gd_row and "e-1" not in gd_row
