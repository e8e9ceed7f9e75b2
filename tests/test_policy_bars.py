"""The learned-policy issue's bars read off policy reports (mups_tools/policy_bars.py)."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from mups_tools.policy_bars import check, summary

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _report(name: str) -> dict:
    return json.loads((RESULTS / f"policy_report_{name}.json").read_text())


def _by_name(report: dict) -> dict:
    return {r["name"]: r for r in check(report)}


def test_the_committed_reports_meet_the_bars_they_are_said_to_meet():
    """README: the learned policy (the default) meets every bar, the reference misses the apex band
    (it hops above it) and the design-dependence bars."""
    learned, reference = _by_name(_report("learned")), _by_name(_report("reference"))
    assert [n for n, r in learned.items() if r["kind"] == "bar" and not r["met"]] == []
    assert learned["apex_m"]["value"] == pytest.approx(0.4132, abs=1e-4)
    assert not learned["roughness"]["met"] and learned["roughness"]["kind"] == "aim"
    assert {n for n, r in reference.items() if r["kind"] == "bar" and not r["met"]} == {
        "apex_m", "leakage_min", "abs_rho_max", "norm_ratio_height", "cos_height"}
    assert reference["apex_m"]["value"] == pytest.approx(0.504, abs=1e-3)  # above the clock's 0.454 m
    assert all(v["states"] == 40 for r in (_report("learned"), _report("reference")) for v in r["leakage"].values())


def test_each_bar_flips_at_its_threshold_and_a_missing_measurement_is_not_met():
    r = copy.deepcopy(_report("learned"))
    r["hopping"]["apex_median"] = 0.40
    assert _by_name(r)["apex_m"]["met"]
    r["hopping"]["apex_median"] = 0.46
    assert _by_name(r)["apex_m"]["met"]
    r["hopping"]["apex_median"] = 0.3999
    assert not _by_name(r)["apex_m"]["met"]
    r["hopping"]["apex_median"] = 0.4601
    assert not _by_name(r)["apex_m"]["met"]
    r["leakage"]["flight"]["knee_speed"] = 0.299  # the smallest of the four leakages counts
    assert _by_name(r)["leakage_min"] == {"name": "leakage_min", "value": 0.299, "bar": "≥ 0.3", "met": False,
                                          "kind": "bar"}
    r["spring_correlation"]["stance_time"]["rho"] = 0.1  # stance time *or* apex: apex +0.70 still meets it
    assert _by_name(r)["abs_rho_max"]["met"]
    r["spring_correlation"]["apex"]["rho"] = -0.49
    assert not _by_name(r)["abs_rho_max"]["met"]
    r["survival"]["diverged_slice"] = 1
    assert not _by_name(r)["diverged"]["met"]
    del r["surrogate_height"]  # a report without the gradquality grid
    r["local_noise"] = []
    r["surrogate_height"] = {"norm_ratio_height": None, "cos_height": float("nan")}  # NaN is written as null
    rows = _by_name(r)
    assert rows["norm_ratio_height"]["value"] is None and not rows["norm_ratio_height"]["met"]
    assert rows["cos_height"]["value"] is None and rows["local_noise"]["value"] is None


def test_summary_names_what_is_not_met_with_its_value():
    line = summary(_report("learned"))
    assert line == "10 of 10 bars met; not met: roughness 0.237 (aim ≤ 0.2), local_noise 0.174 (aim ≤ 0.1)"
    assert summary(_report("reference")).startswith("5 of 10 bars met; not met: apex_m 0.504 (bar in [0.4, 0.46])")
    r = _report("learned_starts4")
    r["roughness"]["fraction"] = 0.19
    assert summary(r) == "10 of 10 bars met"
    r["hopping"]["apex_median"] = 0.47
    assert summary(r) == "9 of 10 bars met; not met: apex_m 0.47 (bar in [0.4, 0.46])"
