"""``python -m surge_bench.gradquality objective=mups_slice grid=8``: surrogate-gradient quality.

Runs :func:`surge_bench.gradcheck.gradient_check` (surrogate gradient vs a central finite
difference of the TRUE objective, step ``step`` in normalised units, one-sided at the box edges)
on a grid x grid mesh over a 2-D objective's box, or on ``n_random`` designs drawn uniformly in
the box with ``seed`` (any dimension). Writes into its run directory:

- ``gradquality.csv``: one row per design: ix/iy (grid only), <param> (physical), x_<param>,
  objective, flagged, then gradient_check's columns (cos, norm_ratio, fd_norm, ad_norm,
  cos_<term>, norm_ratio_<term>, cos_path_<path>, share_path_<path>), for objectives that report
  them per term × path (MUPS) cos_<term>_<path> and norm_ratio_<term>_<path> against the FD of
  that term and fd_share_<term> = ‖FD of the term‖ / ‖FD of the total‖, and for every
  extra step h of ``compare_steps`` cos_h<h> (surrogate vs FD at h), agree_h<h> (FD at h vs FD at
  ``step``) and ratio_h<h> (‖FD_h‖ / ‖FD_step‖);
- ``summary.json`` (``kind: gradquality``): the FD step, the design set, and the median and
  quartiles of every cos / norm-ratio / agree column (NaN rows, e.g. a zero FD, are left out and
  counted).

Why a step of 0.02 by default: the true objective is only piecewise smooth in the design (contact
events, the 50 Hz control and the clips switch discretely), so a tiny step measures the jitter of
those switches rather than the trend the optimizer follows; 0.02 is 1 % of the k_s range and 4 %
of the l_0 range, the scale of SurGE's first mean shift (η0 σ0 √n ≈ 0.03), and
``compare_steps=[0.005,0.01,0.02,0.05]`` measures how much the answer depends on it (SURROGATE.md).

MUPS computes all surrogate gradients in batched passes (``surrogate_batch_detailed``, equal to
per-design calls) and hands them to gradient_check through a small lookup proxy; other objectives
go through their own ``surrogate_detailed``.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from objectives import validate
from objectives.base import Evaluation, Objective, SurrogateResult
from objectives.space import ConfigError
from surge_bench.cli import hydra_entry
from surge_bench.gradcheck import cosine, fd_true_gradients, gradient_check, norm_ratio
from surge_bench.landscape import grid_points
from surge_bench.provenance import git_commit, versions
from surge_bench.records import now_iso, write_json
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators

log = logging.getLogger("surge_bench.gradquality")


class _Batched:
    """The objective, with precomputed surrogate results looked up by design and the last batched
    evaluation memoised (gradient_check and the term × path columns probe the same designs)."""

    def __init__(self, objective: Objective, X: np.ndarray, batch: int):
        self.inner = objective
        self.space = objective.space
        self.has_surrogate = objective.has_surrogate
        self._results: dict[bytes, SurrogateResult] = {}
        self._memo: tuple[bytes, object] | None = None
        for i in range(0, len(X), batch):
            chunk = X[i:i + batch]
            res, ev = objective.surrogate_batch_detailed(chunk, detail=True)
            for p, x in enumerate(chunk):
                one = Evaluation(fitness=ev.fitness[p:p + 1], flagged=ev.flagged[p:p + 1],
                                 terms={k: v[p:p + 1] for k, v in ev.terms.items()}, reasons=ev.reasons[p:p + 1])
                self._results[np.asarray(x, float).tobytes()] = SurrogateResult(
                    value=float(res.values[p]), grad=res.grads[p], evaluation=one, info=res.row(p))

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        return self._results[np.asarray(x, float).tobytes()]

    def evaluate_detailed(self, X: np.ndarray):
        key = np.ascontiguousarray(X, dtype=float).tobytes()
        if self._memo is None or self._memo[0] != key:
            self._memo = (key, self.inner.evaluate_detailed(X))
        return self._memo[1]


def design_set(objective: Objective, grid, n_random, seed: int) -> tuple[pd.DataFrame, np.ndarray, dict]:
    """The designs to check: n_random uniform ones, or a grid x grid mesh of a 2-D objective."""
    space = objective.space
    if n_random is not None:
        if isinstance(n_random, bool) or not isinstance(n_random, int) or n_random < 1:
            raise ConfigError(f"n_random: must be an integer >= 1 or null, got {n_random!r}")
        rng = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(4)[3])
        X = rng.uniform(space.lower, space.upper, size=(n_random, space.dim))
        return pd.DataFrame(index=range(n_random)), X, {"designs": "random", "n_random": n_random, "seed": seed}
    if space.dim != 2:
        raise ConfigError(f"objective: a grid needs a 2-D objective, '{objective.name}' has {space.dim} parameters "
                          f"{list(space.names)}; set n_random=<count> for random designs")
    if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
        raise ConfigError(f"grid: must be an integer >= 2, got {grid!r}")
    ix, iy, X = grid_points(objective, grid)
    return pd.DataFrame({"ix": ix, "iy": iy}), X, {"designs": "grid", "grid": grid}


def _quartiles(values: pd.Series) -> dict:
    v = values.to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"q25": None, "median": None, "q75": None, "n": 0, "n_nan": int(values.size)}
    q25, med, q75 = np.percentile(v, [25, 50, 75])
    return {"q25": float(q25), "median": float(med), "q75": float(q75), "n": int(v.size),
            "n_nan": int(values.size - v.size)}


def gradquality(cfg: DictConfig, run_dir: Path) -> pd.DataFrame:
    """Check the surrogate gradient against finite differences of the true objective; write the CSV and summary."""
    step = validate.positive("step", cfg.step)  # normalised units
    extra_steps = [validate.positive("compare_steps", h) for h in (cfg.get("compare_steps") or [])]
    objective = instantiate_plugin(cfg.objective, "objective", rng=generators(cfg.seed)["objective"])
    if not objective.has_surrogate:
        raise ConfigError(f"objective: '{objective.name}' has no surrogate gradient to check")
    frame, X, designs = design_set(objective, cfg.get("grid"), cfg.get("n_random"), int(cfg.seed))
    names = objective.space.names
    timings = {}

    t = time.perf_counter()
    batched = hasattr(objective, "surrogate_batch_detailed")
    checked = _Batched(objective, X, int(cfg.batch)) if batched else objective
    timings["surrogate_s"] = time.perf_counter() - t
    t = time.perf_counter()
    rows = gradient_check(checked, X, step)
    timings["gradient_check_s"] = time.perf_counter() - t

    phys = objective.space.to_physical(X)
    for j, p in enumerate(names):
        frame[p] = phys[:, j]
    for j, p in enumerate(names):
        frame[f"x_{p}"] = X[:, j]
    results = [checked.surrogate_detailed(x) for x in X]
    frame["objective"] = [r.value for r in results]
    frame["flagged"] = [int(r.evaluation.flagged[0]) if r.evaluation is not None else 0 for r in results]
    extra = pd.DataFrame(rows)
    frame = pd.concat([frame.reset_index(drop=True), extra], axis=1)

    # term × path: each term's gradient through each path against the FD of that term
    if any("grad_term_paths" in r.info for r in results):
        t = time.perf_counter()
        g_fd, terms_fd = fd_true_gradients(checked, X, step)  # memoised: the probes gradient_check evaluated
        for term, g in terms_fd.items():  # how much of the true gradient each term carries
            if term in results[0].info.get("grad_terms", {}):
                frame[f"fd_share_{term}"] = np.linalg.norm(g, axis=1) / np.linalg.norm(g_fd, axis=1)
        for key in results[0].info.get("grad_term_paths", {}):
            term, path = key.split("/")
            if term in terms_fd:
                frame[f"cos_{term}_{path}"] = [cosine(np.asarray(r.info["grad_term_paths"][key]), terms_fd[term][p])
                                               for p, r in enumerate(results)]
                frame[f"norm_ratio_{term}_{path}"] = [norm_ratio(np.asarray(r.info["grad_term_paths"][key]),
                                                                 terms_fd[term][p]) for p, r in enumerate(results)]
        timings["term_paths_s"] = time.perf_counter() - t

    # FD step study
    if extra_steps:
        t = time.perf_counter()
        g_ref, _ = fd_true_gradients(checked, X, step)
        for h in extra_steps:
            g_h = g_ref if h == step else fd_true_gradients(objective, X, h)[0]
            frame[f"cos_h{h:g}"] = [cosine(r.grad, g_h[p]) for p, r in enumerate(results)]
            frame[f"agree_h{h:g}"] = [cosine(g_h[p], g_ref[p]) for p in range(len(X))]
            frame[f"ratio_h{h:g}"] = [norm_ratio(g_h[p], g_ref[p]) for p in range(len(X))]
        timings["step_study_s"] = time.perf_counter() - t

    run_dir.mkdir(parents=True, exist_ok=True)
    frame.to_csv(run_dir / "gradquality.csv", index=False, float_format="%.17g")
    stat_cols = [c for c in frame.columns
                 if c.startswith(("cos", "norm_ratio", "share_path", "fd_share", "agree_", "ratio_h"))]
    stats = {c: _quartiles(frame[c]) for c in stat_cols}
    timings["total_s"] = sum(timings.values())
    summary = {"kind": "gradquality", "status": "complete", "objective": objective.name, "params": list(names),
               "fd": {"step": step, "units": "normalised", "compare_steps": extra_steps,
                      "scheme": "central, one-sided at the box edges"},
               **designs, "n_designs": int(len(X)), "n_flagged": int(frame["flagged"].sum()), "stats": stats, "timings": timings, "versions": versions(),
               "git_commit": git_commit(), "end_time": now_iso()}
    write_json(run_dir / "summary.json", summary)
    lines = [f"{'column':<28} {'q25':>8} {'median':>8} {'q75':>8}  n"]
    for c in stat_cols:
        s = stats[c]
        if s["n"]:
            lines.append(f"{c:<28} {s['q25']:8.3f} {s['median']:8.3f} {s['q75']:8.3f}  {s['n']}")
    log.info("gradient quality of %s on %d designs (FD step %g):\n%s\n-> %s", objective.name, len(X), step,
             "\n".join(lines), run_dir)
    return frame


cli = hydra_entry("gradquality", gradquality)


if __name__ == "__main__":
    cli()
