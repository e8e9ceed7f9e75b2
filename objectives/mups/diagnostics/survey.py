"""The survey's measurements of MUPS objectives (the numbers of NOTES.md): hop success, apex, pitch
and drift of rolled-out designs (:func:`describe`) and the coarse 2-D landscape of the true objective
(:func:`landscape`). The command that composes the objectives and times them against the mj_step
floor is :mod:`mups_tools.survey` (``surge-bench-survey``).
"""
from __future__ import annotations

import numpy as np

from objectives.mups import constants as C
from objectives.space import ConfigError


def hop_stats(tr) -> dict:
    """Per candidate: apex heights of the flights after the first (from standing), peak |pitch|, final |x|."""
    z, c = tr.base[:, :, 1], tr.contact
    apexes = []
    for i in range(z.shape[0]):
        zi = z[i]
        peaks = [zi[k] for k in range(1, zi.size - 1) if zi[k] >= zi[k - 1] and zi[k] > zi[k + 1] and c[i, k] == 0]
        apexes.append(np.array(peaks[1:]))
    return {"apex": apexes, "pitch": np.abs(tr.base[:, :, 2]).max(axis=1), "drift": np.abs(tr.base[:, -1, 0])}


def describe(name: str, obj, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll out designs X, print hop success, apex, pitch and drift; returns (fitness, hopped all steps)."""
    tr = obj.rollout(X)
    ev = obj.evaluation_from(tr)
    s = hop_stats(tr)
    ok = ~tr.failed
    apexes = [a for a, good in zip(s["apex"], ok) if good and a.size]  # none in a rollout shorter than two hops
    apex = np.concatenate(apexes) if apexes else np.array([np.nan])
    print(f"## {name}: {ok.sum()}/{ok.size} hop all {tr.n_steps} steps ({ok.mean():.1%})")
    print(f"apex after the first hop: mean {apex.mean():.3f} m, std {apex.std():.3f}, 5-95% "
          f"[{np.percentile(apex, 5):.3f}, {np.percentile(apex, 95):.3f}]")
    print(f"peak |pitch|: median {np.median(s['pitch'][ok]):.3f} rad, max {s['pitch'][ok].max():.3f}; "
          f"final |x|: median {np.median(s['drift'][ok]):.3f} m, max {s['drift'][ok].max():.3f}")
    for i in np.flatnonzero(~ok):
        d = obj.full_design(X[i:i + 1])[0]
        print(f"  fails: design {np.array2string(d, precision=4)}: {tr.reason[i]}")
    return ev.fitness, ok


def landscape(obj, n: int) -> None:
    """Grid a 2-D objective n x n, describe it, print the grid optimum, the fitness range and the grid."""
    space = obj.space
    if space.dim != 2:
        raise ConfigError(f"slice: the survey grids a 2-D objective, {obj.name!r} has {space.dim} parameters "
                          f"{list(space.names)} (e.g. objective@slice=mups_slice)")
    a0 = np.linspace(space.lower[0], space.upper[0], n)
    a1 = np.linspace(space.lower[1], space.upper[1], n)
    K, L = np.meshgrid(a0, a1)  # xy indexing as the original: the first parameter along columns
    X = np.stack([K.ravel(), L.ravel()], axis=1)
    fixed = ", ".join(f"{p} = {v:.4g}" for p, v in zip(C.PARAM_NAMES, obj.base_design) if p not in space.names)
    fitness, ok = describe(f"{n}x{n} ({', '.join(space.names)}) slice grid of {obj.name}, {fixed}", obj, X)
    ev = obj.evaluate_detailed(X)
    F = fitness.reshape(n, n)
    i, j = np.unravel_index(np.argmin(F), F.shape)
    d = obj.full_design(X[[i * n + j]])[0]
    terms = ", ".join(f"{t} {v[i * n + j]:.3f}" for t, v in ev.terms.items() if t in ("heat", "height"))
    print(f"slice optimum on the grid: k_s = {d[0]:.0f} N/m, l_0 = {d[1]:.4f} m, fitness {F[i, j]:.3f} ({terms})")
    print(f"fitness range over non-failing points: [{fitness[ok].min():.3f}, {fitness[ok].max():.3f}]")
    print(f"fitness grid (rows {space.names[1]} low->high, columns {space.names[0]} low->high):")
    for r in range(n):
        print("  " + " ".join(f"{v:6.2f}" for v in F[r]))
