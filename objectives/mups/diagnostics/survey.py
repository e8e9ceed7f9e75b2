"""Regenerates the numbers of NOTES.md: hop success of the reference policy over the design box,
the coarse 2-D landscape of the true objective, and the evaluate time against the mj_step floor.

    python -m objectives.mups.diagnostics.survey [objective@slice=mups_slice] [objective@full=mups] [grid=16] [random=256] [seed=0] [repeats=5]

Composes ``conf/survey.yaml`` like every other entry: the two objectives it surveys are objective
configs (``slice``: a 2-D one, gridded; ``full``: any, sampled uniformly in its box), so the
survey describes the problems runs solve, with every override a run takes
(e.g. ``full.cost.w_speed=1``). Prints the report and writes it to ``<run dir>/survey.md``.
The mj_step floor is :func:`surge_bench.mups_tools.bench.floor_time` (one home).
"""
from __future__ import annotations

import contextlib
import io
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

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


def timing(make_objective, repeats: int, seed: int = 1) -> None:
    """evaluate of 16 designs (uniform in the objective's box, seed 1) vs the mj_step floor, 1 and 2 threads."""
    from surge_bench.mups_tools.bench import bench_designs, floor_time

    rows = []
    for threads in (1, 2):
        obj = make_objective(threads)
        X = bench_designs(obj.space, 16, seed)
        obj.evaluate(X)  # warm
        t_eval = min(_timed(lambda: obj.evaluate(X)) for _ in range(repeats))
        t_floor = floor_time(obj, X, repeats)
        rows.append((threads, t_eval, t_floor))
    print(f"## evaluate of 16 designs × {obj.n_steps} control × 4 physics steps (min of repeats)")
    print("| threads | evaluate (s) | single-thread mj_step floor (s) | ratio |")
    print("|---|---|---|---|")
    for threads, t_eval, t_floor in rows:
        print(f"| {threads} | {t_eval:.4f} | {t_floor:.4f} | {t_eval / t_floor:.2f} |")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _objective(cfg: DictConfig, key: str, threads=None):
    from surge_bench.run import instantiate_plugin
    from surge_bench.seeding import generators

    node = cfg.get(key)
    if node is None:
        raise ConfigError(f"{key}: no objective config (e.g. objective@{key}=mups)")
    if threads is not None and "threads" in node:
        node = OmegaConf.merge(node, {"threads": int(threads)})
    obj = instantiate_plugin(node, key, rng=generators(cfg.get("seed"))["objective"])
    if not hasattr(obj, "rollout"):
        raise ConfigError(f"{key}: the survey needs a MUPS objective (mups, mups_slice), got {obj.name!r}")
    return obj


def _count(cfg: DictConfig, key: str, minimum: int = 1) -> int:
    value = cfg.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{key}: must be an integer >= {minimum}, got {value!r}")
    return value


class _Tee(io.TextIOBase):
    """Write to several text streams at once (the console and the survey.md buffer)."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


def survey(cfg: DictConfig, run_dir: Path | None = None) -> str:
    """The whole survey for the composed config (conf/survey.yaml); returns the printed text."""
    grid, n_random, repeats, seed = (_count(cfg, "grid", 2), _count(cfg, "random"), _count(cfg, "repeats"),
                                     _count(cfg, "seed", 0))
    slice_obj, full = _objective(cfg, "slice"), _objective(cfg, "full")
    buffer = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buffer)):
        landscape(slice_obj, grid)
        X = np.random.default_rng(seed).uniform(full.space.lower, full.space.upper, size=(n_random, full.space.dim))
        describe(f"{n_random} uniform random {full.space.dim}-D designs of {full.name} (seed {seed})", full, X)
        if cfg.get("timing", True):
            timing(lambda t: _objective(cfg, "full", t), repeats)
    text = buffer.getvalue()
    if run_dir is not None:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        (Path(run_dir) / "survey.md").write_text(text)
    return text


def cli() -> None:
    """The console script (conf/survey.yaml; the one entry factory, :func:`surge_bench.cli.hydra_entry`)."""
    from surge_bench.cli import hydra_entry

    hydra_entry("survey", survey, allocation_threads=False)()


if __name__ == "__main__":
    cli()
