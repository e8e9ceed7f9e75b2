"""Regenerates the numbers of NOTES.md: hop success of the reference policy over the design box,
the coarse 2-D landscape of the true objective, and the evaluate time against the mj_step floor.

    python -m objectives.mups.survey [--grid 16] [--random 256] [--seed 0] [--repeats 5]
"""
from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.objective import MupsObjective


def hop_stats(tr) -> dict:
    """Per candidate: apex heights of the flights after the first (from standing), peak |pitch|, final |x|."""
    z, c = tr.base[:, :, 1], tr.contact
    apexes = []
    for i in range(z.shape[0]):
        zi = z[i]
        peaks = [zi[k] for k in range(1, zi.size - 1) if zi[k] >= zi[k - 1] and zi[k] > zi[k + 1] and c[i, k] == 0]
        apexes.append(np.array(peaks[1:]))
    return {"apex": apexes, "pitch": np.abs(tr.base[:, :, 2]).max(axis=1), "drift": np.abs(tr.base[:, -1, 0])}


def describe(name: str, obj: MupsObjective, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tr = obj.rollout(X)
    ev = obj.evaluation_from(tr)
    s = hop_stats(tr)
    ok = ~tr.failed
    apex = np.concatenate([a for a, good in zip(s["apex"], ok) if good and a.size]) if ok.any() else np.array([np.nan])
    print(f"## {name}: {ok.sum()}/{ok.size} hop all {tr.n_steps} steps ({ok.mean():.1%})")
    print(f"apex after the first hop: mean {apex.mean():.3f} m, std {apex.std():.3f}, 5-95% "
          f"[{np.percentile(apex, 5):.3f}, {np.percentile(apex, 95):.3f}]")
    print(f"peak |pitch|: median {np.median(s['pitch'][ok]):.3f} rad, max {s['pitch'][ok].max():.3f}; "
          f"final |x|: median {np.median(s['drift'][ok]):.3f} m, max {s['drift'][ok].max():.3f}")
    for i in np.flatnonzero(~ok):
        d = obj.full_design(X[i:i + 1])[0]
        print(f"  fails: design {np.array2string(d, precision=4)}: {tr.reason[i]}")
    return ev.fitness, ok


def landscape(obj: MupsObjective, n: int) -> None:
    ks = np.linspace(C.BOUNDS_LOWER[0], C.BOUNDS_UPPER[0], n)
    l0 = np.linspace(C.BOUNDS_LOWER[1], C.BOUNDS_UPPER[1], n)
    K, L = np.meshgrid(ks, l0)  # xy indexing as the original: k_s along columns
    X = np.stack([K.ravel(), L.ravel()], axis=1)
    fitness, ok = describe(f"{n}x{n} (k_s, l_0) slice grid, l_r/l_c nominal", obj, X)
    ev = obj.evaluate_detailed(X)
    F = fitness.reshape(n, n)
    i, j = np.unravel_index(np.argmin(F), F.shape)
    d = obj.full_design(X[[i * n + j]])[0]
    print(f"slice optimum on the grid: k_s = {d[0]:.0f} N/m, l_0 = {d[1]:.4f} m, fitness {F[i, j]:.3f} "
          f"(heat {ev.terms['heat'][i * n + j]:.3f}, height {ev.terms['height'][i * n + j]:.3f})")
    print(f"fitness range over non-failing points: [{fitness[ok].min():.3f}, {fitness[ok].max():.3f}]")
    print("fitness grid (rows l_0 low->high, columns k_s low->high):")
    for r in range(n):
        print("  " + " ".join(f"{v:6.2f}" for v in F[r]))


def floor_time(obj: MupsObjective, X: np.ndarray) -> float:
    """Raw mj_step time for the same number of steps, replaying the rollout's controls per step."""
    tr = obj.rollout(X)
    model = obj.simulator.model
    data = mujoco.MjData(model)
    targets = C.Q0 + C.ACTION_SCALE * tr.action
    start = time.perf_counter()
    for p in range(X.shape[0]):
        mujoco.mj_resetData(model, data)
        data.qpos[:] = (*C.BASE0, *C.Q0)
        for k in range(tr.n_steps):
            data.ctrl[0:2] = targets[p, k]
            data.ctrl[2] = tr.tau_spring_sim[p, k]
            for _ in range(C.DECIMATION):
                mujoco.mj_step(model, data)
    return time.perf_counter() - start


def timing(repeats: int) -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, size=(16, 4))
    rows = []
    for threads in (1, 2):
        obj = MupsObjective(threads=threads)
        obj.evaluate(X)  # warm
        t_eval = min(_timed(lambda: obj.evaluate(X)) for _ in range(repeats))
        t_floor = min(floor_time(obj, X) for _ in range(repeats))
        rows.append((threads, t_eval, t_floor))
    print("## evaluate of 16 designs × 100 control × 4 physics steps (min of repeats)")
    print("| threads | evaluate (s) | single-thread mj_step floor (s) | ratio |")
    print("|---|---|---|---|")
    for threads, t_eval, t_floor in rows:
        print(f"| {threads} | {t_eval:.4f} | {t_floor:.4f} | {t_eval / t_floor:.2f} |")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=16)
    ap.add_argument("--random", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-timing", action="store_true")
    args = ap.parse_args(argv)
    slice_obj = MupsObjective(name="mups_slice", active=["k_s", "l_0"], x0_physical=[8000.0, 0.10], threads=2)
    landscape(slice_obj, args.grid)
    full = MupsObjective(threads=2)
    X = np.random.default_rng(args.seed).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, size=(args.random, 4))
    describe(f"{args.random} uniform random 4-D designs (seed {args.seed})", full, X)
    if not args.no_timing:
        timing(args.repeats)


if __name__ == "__main__":
    main()
