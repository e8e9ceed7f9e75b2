"""Every run in IOHprofiler's format, as IOHexperimenter's ``Analyzer`` logger writes it (version 0.3).

Per method folder ``<out>/<method>/``: ``IOHprofiler_f<id>_<problem>.json`` (version, suite, function_id,
function_name, maximization false, algorithm {name, info}, attributes [evaluations, raw_y],
experiment_attributes, scenarios: one per dimension with its ``path`` and runs [{instance, evals, best
{evals, y, x}}]) and ``data_f<id>_<problem>/IOHprofiler_f<id>_DIM<D>.dat``: per run a header line
``evaluations raw_y`` and one row per candidate (the ``ALWAYS`` trigger) at its exact evaluation index.
``raw_y`` is the recorded fitness: f − f_opt on BBOB (as IOH logs BBOB), the raw f where the optimum is
unknown (MUPS). ``evals`` is what the run spent, surrogate rollouts included; a run whose first
evaluation is not a candidate (SurGE's rollout at the mean) opens with ``1 inf`` (no candidate value yet:
IOH readers start a run at evaluation 1). ``best``: the first candidate with the lowest fitness.

Problems: BBOB pools instances and dimensions per function (function_id = the BBOB function, suite
``BBOB``); every other problem is its own function, ids 1001, 1002, ... in the order of the problem
labels of the export (function_name = the label, suite ``surge-bench``).
"""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from analysis.export_runs import ExportRun, slug
from surge_bench.provenance import versions

WHAT = "runs"
VERSION = "0.3.22"  # the IOHexperimenter version whose layout this follows
FIRST_OTHER_ID = 1001


def select(runs: list[ExportRun]) -> tuple[list[ExportRun], list[tuple[str, str]]]:
    """Every run is exported."""
    return list(runs), []


def functions(runs: list[ExportRun]) -> dict[str, tuple[int, str, str, int]]:
    """problem label -> (function_id, function_name, suite, instance) of each run's problem."""
    others = sorted({r.problem for r in runs if not r.is_bbob})
    out = {}
    for r in runs:
        if r.is_bbob:
            fn = int(r.info["function"])
            out[r.problem] = (fn, f"bbob_f{fn}", "BBOB", int(r.info["instance"]))
        else:
            out[r.problem] = (FIRST_OTHER_ID + others.index(r.problem), r.problem, "surge-bench", 1)
    return out


def run_block(run: ExportRun) -> str:
    """The .dat block of one run: header, then ``evaluation fitness`` per candidate."""
    rows = ["evaluations raw_y\n"]
    if run.evaluations[0] > 1:
        rows.append("1 inf\n")
    rows += [f"{int(e)} {float(y)!r}\n" for e, y in zip(run.evaluations, run.fitness)]
    return "".join(rows)


def write(runs: list[ExportRun], out: Path) -> list[Path]:
    """Write the runs under ``out`` (one folder per method, one JSON per problem); returns the files."""
    ids = functions(runs)
    groups: dict[tuple, list[ExportRun]] = defaultdict(list)
    for run in runs:
        fid, name, suite, _ = ids[run.problem]
        groups[(run.method, fid, name, suite)].append(run)
    files = []
    for (method, fid, name, suite), members in sorted(groups.items()):
        folder = Path(out) / slug(method)
        data = f"data_f{fid}_{slug(name)}"
        (folder / data).mkdir(parents=True, exist_ok=True)
        scenarios = []
        for dim in sorted({r.dim for r in members}):
            runs_d = sorted((r for r in members if r.dim == dim), key=lambda r: (ids[r.problem][3], r.seed, r.path))
            rel = f"{data}/IOHprofiler_f{fid}_DIM{dim}.dat"
            (folder / rel).write_text("".join(run_block(r) for r in runs_d))
            files.append(folder / rel)
            scenarios.append({"dimension": dim, "path": rel, "runs": [_run_entry(r, ids[r.problem][3]) for r in runs_d]})
        doc = {"version": VERSION, "suite": suite, "function_id": fid, "function_name": name, "maximization": False,
               "algorithm": {"name": method, "info": f"surge-bench {versions().get('surge-bench', '')}".strip()},
               "attributes": ["evaluations", "raw_y"],
               "experiment_attributes": [{"y_is": "f - f_opt" if suite == "BBOB" else "f (optimum unknown)"},
                                         {"evaluations_count": "every objective evaluation, surrogate rollouts included"}],
               "scenarios": scenarios}
        path = folder / f"IOHprofiler_f{fid}_{slug(name)}.json"
        path.write_text(json.dumps(doc, indent=1) + "\n")
        files.append(path)
    return files


def _run_entry(run: ExportRun, instance: int) -> dict:
    b = int(np.argmin(run.fitness))
    return {"instance": instance, "evals": run.total, "seed": run.seed, "record": run.path,
            "best": {"evals": int(run.evaluations[b]), "y": float(run.fitness[b]), "x": run.designs[b].tolist()}}
