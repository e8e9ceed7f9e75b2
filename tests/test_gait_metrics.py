"""Hop timing metrics and the clock's apex budget (objectives.mups.diagnostics.gait_metrics, .apex_budget)."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from objectives.mups import constants as C
from objectives.mups.diagnostics import gait_metrics as G
from objectives.mups.diagnostics.apex_budget import (
    apex_budget,
    ballistic_apex,
    clock_schedule,
    flight_for_apex,
    standing_height_max,
)
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import Policy, ReferencePolicy
from objectives.mups.sim import load_model


def test_standing_height_max_is_the_highest_hip_with_the_foot_on_the_ground():
    """Scan hip and knee over their ranges with MuJoCo's kinematics: the hip's height above the foot
    wheel's lowest point never exceeds the bound, and reaches it at the knee's extension limit."""
    model = load_model()
    data = mujoco.MjData(model)
    foot = model.body("Foot").id
    best = 0.0
    for knee in np.linspace(*model.jnt_range[model.joint("Knee").id], 14):
        for hip in np.linspace(*model.jnt_range[model.joint("Hip").id], 200):
            data.qpos[:] = (0.0, 1.0, 0.0, hip, knee)
            mujoco.mj_kinematics(model, data)
            best = max(best, 1.0 - data.xpos[foot][2] + C.FOOT_RADIUS)
    h = standing_height_max(model)
    assert best <= h + 1e-9 and best == pytest.approx(h, abs=2e-4)
    assert h == pytest.approx(0.3583, abs=1e-4)


def test_clock_schedule_matches_the_facts():
    """Stance while sin 2πφ ≤ −1/3: 0.392 of the 0.4 s period (facts §9.7), 7 of 20 ticks at 50 Hz."""
    c = clock_schedule()
    assert c["stance_fraction"] == pytest.approx((math.pi - 2 * math.asin(1 / 3)) / (2 * math.pi))
    assert c["stance_fraction"] == pytest.approx(0.392, abs=1e-3)
    assert (c["ticks_per_period"], c["stance_ticks"], c["flight_ticks"]) == (20, 7, 13)
    assert c["flight_max_s"] == pytest.approx(0.28) and c["stance_min_s"] == pytest.approx(0.12)
    assert c["flight_s"] + c["stance_s"] == pytest.approx(0.4)


def test_ballistic_apex_and_flight_for_apex_are_inverse():
    assert ballistic_apex(0.3, 0.0) == 0.3
    assert ballistic_apex(0.3, 0.2) == pytest.approx(0.3 + 9.81 * 0.1 ** 2 / 2)
    for apex in (0.31, 0.45, 0.6):
        assert ballistic_apex(0.3, flight_for_apex(apex, 0.3)) == pytest.approx(apex)
    assert flight_for_apex(0.2, 0.3) == 0.0


def test_apex_budget_of_the_model():
    b = apex_budget(load_model())
    assert b["apex_max_continuous_m"] == pytest.approx(0.431, abs=1e-3)
    assert b["apex_max_ticks_m"] == pytest.approx(0.454, abs=1e-3)
    # the band (APEX_BAND's docstring) holds both clock bounds: a clock-following gait can reach it
    assert b["apex_band"][0] < b["apex_max_continuous_m"] < b["apex_max_ticks_m"] < b["apex_band"][1]
    assert b["flight_needed_s"] + b["stance_left_s"] == pytest.approx(0.4)


POLICIES = {"reference": ReferencePolicy.from_task, "learned": LearnedPolicy.from_task}


@pytest.mark.parametrize("policy", ["reference", "learned"])
def test_hop_timing_of_real_rollouts(policy):
    """Lift-offs never happen above the leg's reach; stance + flight tile the time between touchdowns;
    no hop rises above the ballistic apex of its flight time from that reach (apex_budget's bound)."""
    obj = MupsObjective(policy=POLICIES[policy], threads=1)
    X = np.random.default_rng(3).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (6, 4))
    tr = obj.rollout(X)
    m = G.hop_metrics(tr)
    assert not m["failed"].any()
    h_max = standing_height_max(obj.simulator.model)
    knee_limit = obj.simulator.model.jnt_range[obj.simulator.model.joint("Knee").id][1]
    clearance = G.foot_clearance(tr)
    for i, (stances, flights, lifts) in enumerate(zip(G.stance_times(tr), G.flight_times(tr), G.liftoff_states(tr))):
        down, up = G._crossings(clearance[i])
        assert lifts.shape == (len(up), 2) and flights.size >= len(up) - 1
        assert (lifts[:, 0] <= h_max + 2e-3).all() and (lifts[:, 1] <= knee_limit + 0.02).all()
        assert (flights > 0).all() and (stances > 0).all()
        shift = int(up[0] < down[0])  # the rollout may start in contact: a lift-off comes first
        gaps = np.diff(down) * C.CONTROL_DT
        n = min(gaps.size, stances.size, flights.size - shift)
        assert n >= 2
        np.testing.assert_allclose(stances[:n] + flights[shift:shift + n], gaps[:n], atol=1e-12)
    for rows in G.flight_apexes(tr):  # every hop stays under the ballistic apex of its flight time
        assert rows.shape[0] >= 3
        bound = np.array([ballistic_apex(h_max, t) for t in rows[:, 0]])
        assert (rows[:, 1] <= bound + 2e-3).all()


def test_apex_budget_table_script(capsys):
    """surge-bench-study apex-budget: one row per checkpoint; bad arguments are one line, exit 2."""
    from mups_tools.study import apex_budget as mod
    from objectives.mups.learned.checkpoint import SHIPPED
    assert mod.main([f"shipped={SHIPPED}", "--designs", "4"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == mod.HEADER and len(lines) == 3 and lines[2].startswith("| shipped | ")
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert 0.35 < float(cells[2]) < 0.5 and 0.2 < float(cells[3]) < 0.35
    assert mod.main(["no-label"]) == 2
    assert mod.main(["x=/nonexistent/policy.pt", "--designs", "2"]) == 2
    assert mod.main([f"shipped={SHIPPED}", "--designs", "0"]) == 2
    assert "surge-bench-study apex-budget:" in capsys.readouterr().err


def test_apex_budget_figure_draws_every_hop(tmp_path):
    """--figure writes PNG, PDF and the hops it drew (both policies, the reference by name)."""
    import pandas as pd

    from mups_tools.study import apex_budget as mod
    from objectives.mups.learned.checkpoint import SHIPPED
    fig = tmp_path / "fig" / "budget.png"
    assert mod.main(["ref=reference", f"learned={SHIPPED}", "--designs", "3", "--figure", str(fig)]) == 0
    assert fig.stat().st_size > 10_000 and fig.with_suffix(".pdf").is_file()
    hops = pd.read_csv(tmp_path / "fig" / "budget_hops.csv")
    assert set(hops.policy) == {"ref", "learned"} and len(hops) >= 12
    assert hops.flight_s.between(0, 1).all() and hops.apex_m.between(0.25, 0.7).all()


def test_hops_against_budget():
    from objectives.mups.diagnostics.apex_budget import hops_against_budget

    b = apex_budget(load_model())
    h = b["standing_height_max_m"]
    hops = np.array([[0.2, ballistic_apex(h, 0.2) - 0.01], [0.3, ballistic_apex(h, 0.3) - 0.03]])
    r = hops_against_budget(hops, b)
    assert r["hops"] == 2 and r["apex_below_bound_median_m"] == pytest.approx(0.02)
    assert r["flights_over_tick_limit"] == 0.5
    assert hops_against_budget(np.zeros((0, 2)), b)["hops"] == 0


def test_leakage_spread_of_known_deviations():
    """Pooled ratio = RMS(adapted) / RMS(counterfactual); the bootstrap interval and the per-state
    quartiles are a point where every state has the same ratio, and spread where states differ."""
    rng = np.random.default_rng(0)
    cf = [rng.standard_normal((5, 2)) for _ in range(40)]
    same = [0.5 * c for c in cf]
    np.testing.assert_allclose(G._leakage_ratio(same, cf), [0.5, 0.5])
    sp = G._leakage_spread(same, cf, np.random.default_rng(1))
    for key in ("vz", "knee_speed"):
        np.testing.assert_allclose(sp[key]["bootstrap_5_95"], [0.5, 0.5])
        np.testing.assert_allclose(sp[key]["per_state_quartiles"], [0.5, 0.5, 0.5])
    mixed = [(0.2 if j % 2 else 0.8) * c for j, c in enumerate(cf)]
    pooled = G._leakage_ratio(mixed, cf)
    sp = G._leakage_spread(mixed, cf, np.random.default_rng(1))
    for j, key in enumerate(("vz", "knee_speed")):
        lo, hi = sp[key]["bootstrap_5_95"]
        q1, med, q3 = sp[key]["per_state_quartiles"]
        assert 0.2 < lo < pooled[j] < hi < 0.8
        assert q1 == pytest.approx(0.2) and q3 == pytest.approx(0.8)


class _DesignBlind(Policy):
    """The reference controller fed the nominal design whatever the design: leakage must be exactly 1."""

    name = "design_blind"

    def __init__(self, task):
        self.inner = ReferencePolicy.from_task(task)
        self.nominal = np.asarray(G.NAMED_DESIGNS["nominal"])

    def act(self, obs, design, k=None):
        return self.inner.act(obs, np.broadcast_to(self.nominal, np.shape(design)).copy(), k)

    def forward(self, obs, actions, design):
        import torch

        return self.inner.forward(obs, actions, torch.as_tensor(self.nominal, dtype=design.dtype).expand_as(design))


@pytest.mark.parametrize("policy,blind", [(ReferencePolicy.from_task, False), (_DesignBlind, True)])
def test_one_step_leakage_of_real_states(policy, blind):
    """Real rollouts: the states sampled per phase, the spread beside the pooled ratio; a policy that
    ignores the design leaks exactly as much as the counterfactual (ratio 1, every state)."""
    obj = MupsObjective(policy=policy, threads=1)
    out = G.one_step_leakage(obj, G.latin_hypercube(6, 0), n_states=5, seed=0)
    assert set(out) == {"stance", "flight"}
    for v in out.values():
        assert v["states"] == 5
        for key in ("vz", "knee_speed"):
            lo, hi = v["spread"][key]["bootstrap_5_95"]
            q = v["spread"][key]["per_state_quartiles"]
            assert lo <= hi and q[0] <= q[1] <= q[2]
            if blind:
                assert v[key] == pytest.approx(1.0, abs=1e-12)
                np.testing.assert_allclose([lo, hi, *q], 1.0, atol=1e-12)
            else:
                assert 0.0 <= v[key] < 0.5  # the reference cancels most of the spring (its report: < 0.07)


def test_partial_spearman_holds_the_other_parameters():
    """y rises with x but far more with z: the plain ρ(x, y) is diluted, the partial one (z held) is
    not; a w unrelated to y has no partial correlation either."""
    rng = np.random.default_rng(0)
    x, z, noise = rng.uniform(size=400), rng.uniform(size=400), rng.normal(0, 0.02, 400)
    y = 0.2 * x + 2.0 * z + noise
    plain = stats_spearman(x, y)
    rho, p = G.partial_spearman(x, y, z[:, None])
    assert plain < 0.3 and rho > 0.8 and p < 1e-10
    w = rng.uniform(size=400)
    rho_none, p_none = G.partial_spearman(w, 2.0 * z + noise, z[:, None])
    assert abs(rho_none) < 0.15 and p_none > 0.01


def stats_spearman(a, b):
    from scipy import stats

    return float(stats.spearmanr(a, b).statistic)
