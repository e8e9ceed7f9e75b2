"""``surge-bench-survey`` (``python -m mups_tools.survey``): hop success of the reference policy over the
design box, the coarse 2-D landscape of the true objective, and the evaluate time against the mj_step
floor (the numbers of NOTES.md).

    python -m mups_tools.survey [objective@slice=mups_slice] [objective@full=mups] [grid=16] [random=256] [seed=0] [repeats=5]

Composes ``conf/survey.yaml`` like every other entry: the two objectives it surveys are objective
configs (``slice``: a 2-D one, gridded; ``full``: any, sampled uniformly in its box), so the
survey describes the problems runs solve, with every override a run takes
(e.g. ``full.cost.w_speed=1``). Prints the report and writes it to ``<run dir>/survey.md``.
The measurements are :mod:`objectives.mups.diagnostics.survey`'s; the mj_step floor is
:func:`mups_tools.bench.floor_time` (one home).
"""
from __future__ import annotations

import contextlib
import io
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from mups_tools.bench import bench_designs, floor_time
from objectives.mups.diagnostics.survey import describe, landscape
from objectives.space import ConfigError
from surge_bench.cli import hydra_entry
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators


def timing(make_objective, repeats: int, seed: int = 1) -> None:
    """evaluate of 16 designs (uniform in the objective's box, seed 1) vs the mj_step floor, 1 and 2 threads."""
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


cli = hydra_entry("survey", survey, allocation_threads=False)


if __name__ == "__main__":
    cli()
