"""BBOB runs in COCO's data format, as ``cocoex``'s ``bbob`` observer writes it (data_format ``bbob-new2``).

Per method folder ``<out>/<method>/``: ``bbobexp_f<F>.info`` (one three-line block per dimension: header,
comment, ``data_f<F>/bbobexp_f<F>_DIM<D>.dat, <instance>:<evaluations>|<final f − f_opt>, ...``) and
``data_f<F>/bbobexp_f<F>_DIM<D>.dat`` / ``.tdat`` (one block per run, opened by a ``%`` header line naming
f_opt). Row columns: evaluations, constraint evaluations (0), best f − f_opt so far, measured f (= recorded
fitness + f_opt), best measured f, x_1..x_n. ``.dat`` rows: the first evaluation, every evaluation that
improves the best f − f_opt (a superset of the observer's target triggers, so the runtimes cocopp reads are
exact) and the last; ``.tdat`` rows: evaluations ⌊10^(i/20)⌋ and {1, 2, 5}·D·10^k (the observer's
evaluation triggers) and the last. The last row of a block holds the best design, as the observer's
finalisation does. Numbers carry 17 significant digits (the observer's 10 would round the records).
Only COCO's dimensions (2, 3, 5, 10, 20, 40): cocopp stops on any other. Instances are pycma's numbering, which is COCO's (rseed = function + 10^4 · instance); values are the
project's f (``objectives/bbob.py``).
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from analysis.export_runs import ExportRun, slug

WHAT = "BBOB runs (objective=bbob)"
PRECISION = 1e-8  # COCO's final target f − f_opt
DIMENSIONS = (2, 3, 5, 10, 20, 40)  # COCO's bbob suite: cocopp's reference data (best 2009) has no others


def select(runs: list[ExportRun]) -> tuple[list[ExportRun], list[tuple[str, str]]]:
    """(BBOB runs at COCO's dimensions whose candidates are evaluations 1..N, [(folder, why left out)])."""
    kept, left = [], []
    for run in runs:
        if not run.is_bbob:
            left.append((run.path, f"problem {run.problem} is not BBOB (summary.json's objective_info.suite is not "
                                   "'bbob'; the coco export takes objective=bbob)"))
        elif run.dim not in DIMENSIONS:
            left.append((run.path, f"dimension {run.dim} is not one of COCO's BBOB dimensions {DIMENSIONS} "
                                   "(cocopp's reference data has no other; run objective.dim=5 or another of them)"))
        elif not np.array_equal(run.evaluations, np.arange(1, len(run.evaluations) + 1)) or run.total != len(
                run.evaluations):
            left.append((run.path, "evaluations without a candidate (COCO logs every evaluation's value)"))
        else:
            kept.append(run)
    return kept, left


def eval_triggers(total: int, dim: int) -> np.ndarray:
    """Evaluations the observer's .tdat logs: ⌊10^(i/20)⌋, {1, 2, 5}·D·10^k, and the last one."""
    grid = {int(np.floor(10 ** (i / 20) + 1e-9)) for i in range(int(20 * np.log10(max(total, 1))) + 2)}
    k, by_dim = 0, set()
    while dim * 10 ** k <= total:
        by_dim |= {m * dim * 10 ** k for m in (1, 2, 5)}
        k += 1
    return np.array(sorted(e for e in grid | by_dim | {total} if 1 <= e <= total))


def _row(e: int, best: float, measured: float, fopt: float, x: np.ndarray) -> str:
    xs = " ".join(f"{v:+.16e}" for v in x)
    return f"{e} 0 {best:+.16e} {measured + fopt:+.16e} {best + fopt:+.16e} {xs}\n"


def _header(fopt: float, dim: int) -> str:
    return ("% f evaluations | g evaluations | best noise-free fitness - Fopt ({:.12e}) + sum g_i+ | measured fitness"
            " | best measured fitness or single-digit g-values | {}\n").format(
        fopt, " | ".join(f"x{i + 1}" for i in range(min(dim, 2))) + "...")


def run_blocks(run: ExportRun) -> tuple[str, str]:
    """(.dat block, .tdat block) of one run."""
    f, X, fopt = run.fitness, run.designs, float(run.info.get("fopt_raw", 0.0))
    best = np.minimum.accumulate(f)
    last, b = len(f) - 1, int(np.argmin(f))  # the first candidate with the best value
    improved = [0] + [i for i in range(1, len(f)) if best[i] < best[i - 1]]
    dat = [_row(i + 1, best[i], f[i], fopt, X[i]) for i in improved if i != last]
    dat.append(_row(last + 1, best[last], f[b], fopt, X[b]))
    tdat = [_row(e, best[e - 1], f[e - 1], fopt, X[e - 1]) for e in eval_triggers(len(f), run.dim) if e - 1 != last]
    tdat.append(dat[-1])
    header = _header(fopt, run.dim)
    return header + "".join(dat), header + "".join(tdat)


def write(runs: list[ExportRun], out: Path) -> list[Path]:
    """Write the runs under ``out`` (one folder per method); returns the files written."""
    groups: dict[tuple, list[ExportRun]] = defaultdict(list)
    for run in runs:
        groups[(run.method, int(run.info["function"]), run.dim)].append(run)
    infos: dict[tuple, list[str]] = defaultdict(list)
    files = []
    for (method, fn, dim), members in sorted(groups.items()):
        members.sort(key=lambda r: (int(r.info["instance"]), r.seed, r.path))
        folder = Path(out) / slug(method)
        rel = f"data_f{fn}/bbobexp_f{fn}_DIM{dim}"
        (folder / f"data_f{fn}").mkdir(parents=True, exist_ok=True)
        blocks = [run_blocks(r) for r in members]
        for ext, part in ((".dat", 0), (".tdat", 1)):
            path = folder / (rel + ext)
            path.write_text("".join(b[part] for b in blocks))
            files.append(path)
        trials = ", ".join(f"{int(r.info['instance'])}:{r.total}|{np.min(r.fitness):.1e}" for r in members)
        infos[(method, fn)].append(
            f"suite = 'bbob', funcId = {fn}, DIM = {dim}, Precision = {PRECISION:.3e}, algId = '{method}', "
            f"coco_version = '2.8.2', logger = 'bbob', data_format = 'bbob-new2'\n"
            f"% exported by python -m analysis.export coco from surge-bench run records\n"
            f"{rel}.dat, {trials}\n")
    for (method, fn), blocks in infos.items():
        path = Path(out) / slug(method) / f"bbobexp_f{fn}.info"
        path.write_text("".join(blocks))
        files.append(path)
    return files
