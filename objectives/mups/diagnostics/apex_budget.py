"""How high a hop can go while its contacts follow the policy's 0.4 s clock (facts §9.1, §9.7).

The phase reward pays +1 at a control tick whose foot contact equals the clock's wish (stance while
sin 2πφ ≤ −1/3) and −1 otherwise. At 50 Hz the wish is stance at 7 of the 20 ticks of a period (the
continuous clock: 0.392 of it), so a gait that never loses a tick can fly at most from just after the
last stance tick to just before the next one, (flight ticks + 1) × 0.02 s = 0.28 s; the continuous
schedule's flight is 0.243 s. In flight the hip is ballistic, and it can neither lift off nor touch
down higher than the leg reaches with the knee at its extension limit (:func:`standing_height_max`,
``leg_length`` of the objective's policy module at the model's knee range), so

    apex ≤ h_max + g (t_flight / 2)² / 2          (:func:`ballistic_apex`)

and a hop to ``apex`` needs t_flight ≥ 2 √(2 (apex − h) / g) (:func:`flight_for_apex`). Nothing here
simulates: it bounds what any clock-following policy can do in this model, to read the measured apex
against (``mups_tools.policy_report``).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.formulas.frame import PHASE_PERIOD, STANCE_THRESHOLD, stance_wanted
from objectives.mups.policy import leg_length

APEX_BAND = (0.40, 0.46)
"""m: the bar on the median apex over hops 2+ (``mups_tools.policy_bars``). The learned-policy issue set
(0.45, 0.55) m before this module's bound existed: a clock-following hop peaks at most 0.454 m on the hip
(:func:`apex_budget`: 0.358 m lift-off at full extension plus the ballistic rise of the 0.28 s that lose
no tick; ≈ 0.468 m on the centre of mass), and every measured hop that reached 0.45 m broke the clock.
A band whose lower edge needs the clock broken contradicts the clock bar, so the co-design-suite issue
moved it to (0.40, 0.46) m: from a hop clearly above the 0.358 m stance height to just over the bound."""


def _longest_run(flags: np.ndarray, value: bool) -> int:
    """Longest cyclic run of ``value`` in ``flags``."""
    doubled = np.concatenate([flags, flags])
    best = run = 0
    for f in doubled:
        run = run + 1 if f == value else 0
        best = max(best, run)
    return min(best, flags.size)


def clock_schedule() -> dict:
    """The clock's stance/flight split: continuous (fraction of the period with sin 2πφ ≤ −1/3) and as
    the reward samples it at the control ticks of one period (ticks, and the longest flight and
    shortest stance that lose no tick)."""
    ticks = int(round(PHASE_PERIOD / C.CONTROL_DT))
    wanted = stance_wanted(np.arange(1, ticks + 1))
    stance_fraction = (math.pi + 2.0 * math.asin(STANCE_THRESHOLD)) / (2.0 * math.pi)
    stance_ticks, flight_ticks = _longest_run(wanted, True), _longest_run(wanted, False)
    return {"period_s": PHASE_PERIOD, "ticks_per_period": ticks,
            "stance_fraction": stance_fraction,
            "stance_s": stance_fraction * PHASE_PERIOD, "flight_s": (1.0 - stance_fraction) * PHASE_PERIOD,
            "stance_ticks": int(wanted.sum()), "flight_ticks": ticks - int(wanted.sum()),
            "flight_max_s": (flight_ticks + 1) * C.CONTROL_DT,
            "stance_min_s": (stance_ticks - 1) * C.CONTROL_DT}


def standing_height_max(model: mujoco.MjModel) -> float:
    """The highest hip above flat ground with the foot touching it: the leg at the knee's extension
    limit of ``model`` (the leg length grows as the knee straightens), pointing straight down."""
    knee_hi = float(model.jnt_range[model.joint("Knee").id][1])
    ell, _ = leg_length(knee_hi)
    return ell + C.FOOT_RADIUS


def ballistic_apex(height: float, flight_s: float) -> float:
    """Apex of a flight of ``flight_s`` that lifts off and lands at hip height ``height``."""
    return height + 0.5 * C.GRAVITY * (0.5 * flight_s) ** 2


def flight_for_apex(apex: float, height: float) -> float:
    """The flight time a hop to ``apex`` needs when it lifts off and lands at ``height``."""
    return 2.0 * math.sqrt(2.0 * max(apex - height, 0.0) / C.GRAVITY)


def apex_budget(model: mujoco.MjModel, apex_band: tuple[float, float] = APEX_BAND) -> dict:
    """The bounds of the module docstring for ``model``: the highest lift-off, the apex the clock allows
    (continuous schedule and sampled ticks) and the flight (and stance left of the period) that the
    lower edge of ``apex_band`` needs."""
    clock = clock_schedule()
    h = standing_height_max(model)
    need = flight_for_apex(apex_band[0], h)
    return {"standing_height_max_m": h, "clock": clock,
            "apex_max_continuous_m": ballistic_apex(h, clock["flight_s"]),
            "apex_max_ticks_m": ballistic_apex(h, clock["flight_max_s"]),
            "apex_band": list(apex_band), "flight_needed_s": need, "stance_left_s": PHASE_PERIOD - need}


def hops_against_budget(hops: np.ndarray, budget: dict) -> dict:
    """Measured hops (n, 2) = (flight time s, apex m) (``gait_metrics.flight_apexes``) read against
    :func:`apex_budget`: how many, the median of how far each apex stays under the ballistic apex of
    its flight time from full extension, and the share of flights longer than the clock allows
    without losing a tick."""
    hops = np.asarray(hops, dtype=float).reshape(-1, 2)
    if not hops.size:
        return {"hops": 0, "apex_below_bound_median_m": float("nan"), "flights_over_tick_limit": float("nan")}
    h = budget["standing_height_max_m"]
    under = [ballistic_apex(h, t) - a for t, a in hops]
    return {"hops": int(hops.shape[0]), "apex_below_bound_median_m": float(np.median(under)),
            "flights_over_tick_limit": float((hops[:, 0] > budget["clock"]["flight_max_s"]).mean())}
