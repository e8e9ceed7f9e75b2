"""Command line: ``python -m analysis [RUN_OR_SWEEP_DIRS ...] [--out DIR]``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analysis import load, naming, paths, query, report, style
from surge_bench import robustness
from surge_bench.committed_results import dirty_results_refusal


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis`` (folders, --out, --baseline, --bootstrap, ...)."""
    p = argparse.ArgumentParser(
        prog="python -m analysis",
        description=(
            "Regenerate the paper's tables and figures from surge-bench run records. Finds every "
            "run folder (summary.json / generations.csv / population.csv + .hydra/config.yaml) and "
            "landscape record (landscape.csv) under the given folders, whatever their names, and "
            "writes table.md, table.tex, figures.md (captions), runs.md (every run with its status; "
            "failed and incomplete runs are listed, not dropped silently), the figures as PNG and "
            "PDF, and the tidy frames as CSV. Per problem: BSF vs generation (bsf_*), BSF vs "
            "cumulative evaluations (bsf_evals_*), design parameters (params_*), runtime ECDF "
            "(ecdf_*), per-term costs when population.csv has term_<t> columns (terms_* plus a "
            "table), the spring torque for UPS parameters (spring_*); for a sweep over one numeric "
            "objective key, final BSF vs that key (bias_*); landscapes where landscape.csv exists. Runs "
            "spanning several problems add the suite-level comparison (COCO-style target ladder from f(x0), "
            "fixed targets from references.csv, runtime ECDF suite_ecdf*, ERT with intervals, IQM leaderboard, "
            "critical difference): suite_table.md, suite_*.csv."),
        epilog=("Problems vs methods: config keys under objective.* that differ between the runs of "
                "one objective define the PROBLEM, a facet with its own table section, figures, "
                "ECDF targets and p-values against the --baseline method on the same problem, e.g. "
                "'rosenbrock (surrogate.angle_deg=30)'. Other differing keys (optimizer.*, "
                "generations, ...; seed and hydra.* excluded) split a method into VARIANTS, e.g. "
                "'SurGE (eta0=0.3)'. Table numbers have 4 significant digits, scientific below 1e-3 "
                "and from 1e5. Only complete runs enter the statistics unless --include-incomplete "
                "is given. Labels, colours and order of the methods come from each optimizer YAML's "
                "display: {label, colour, order} block, recorded in summary.json."),
    )
    p.add_argument("dirs", nargs="*", type=Path, metavar="RUN_OR_SWEEP_DIRS",
                   default=[Path("outputs")],
                   help="run, multirun or landscape folders to search recursively (default: outputs)")
    p.add_argument("--out", type=Path, default=Path("outputs/report"), help="report folder (default: outputs/report)")
    p.add_argument("--include-incomplete", action="store_true",
                   help="also use running, interrupted and failed runs (up to their last generation) in the statistics")
    p.add_argument("--baseline", default=style.DEFAULT_BASELINE,
                   help="optimizer config name the rank-sum p-values compare against (default: %(default)s)")
    p.add_argument("--bootstrap", type=int, default=10_000, help="bootstrap resamples for the 95%% CI (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap generator (default: %(default)s)")
    p.add_argument("--evals-axis", choices=("auto", "log", "linear"), default="auto",
                   help="x-axis of the BSF-vs-evaluations figures; auto: log when the evaluations span "
                        "two decades or more (default: %(default)s)")
    p.add_argument("--bsf-yscale", choices=("auto", "log", "linear"), default="auto",
                   help="y-axis of both BSF figures; auto: log when the mean BSF curves are positive and "
                        "span three decades or more (default: %(default)s)")
    robust = robustness.defaults()
    p.add_argument("--robust-k", type=int, default=robust["k"],
                   help="K of the robust scores to show (python -m surge_bench.robustness; default: %(default)s)")
    p.add_argument("--robust-sigma", type=float, default=robust["sigma"],
                   help="sigma of the robust scores to show, normalised units (default: %(default)s)")
    p.add_argument("--robust-seed", type=int, default=robust["seed"],
                   help="seed of the robust scores' perturbations (default: %(default)s)")
    p.add_argument("--at-generations", metavar="G[,G...]", default="",
                   help="also compare the BSF at these generations (comma-separated integers >= 0; a table per "
                        "problem in table.md and bsf_at_generations.csv), e.g. 5,10,20")
    p.add_argument("--where", metavar="SQL", default=None,
                   help="select runs by a SQL condition on the runs table of python -m analysis.query, e.g. "
                        "\"optimizer.eta0 = 0.3 AND objective = 'mups'\" (config keys are columns)")
    p.add_argument("--references", type=Path, default=None,
                   help="the suite's reference file of fixed targets (python -m analysis.references; default: "
                        "docs/results/suite/references.csv)")
    p.add_argument("--problems", default=None, metavar="P[,P...]",
                   help="draw per-problem figures for these problems only (comma-separated labels; default: the "
                        f"first {report.MAX_PROBLEM_FIGURES}, as PNG previews without PDF when there are more); "
                        "suite-level figures are always drawn")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="processes that draw the figures (forked, when there are at least "
                        f"{report.MIN_PARALLEL_FIGURES}; 1: all in this process; default: the cores available, at most 4: "
                        f"{report.default_jobs()} here); the files are the same either way")
    p.add_argument("--allow-dirty", action="store_true",
                   help="write into docs/results/ even when this checkout or a run it reads records a -dirty git "
                        "commit (refused by default: committed results come from committed code)")
    return p


def recorded_commits(dirs) -> set[str]:
    """Every ``git_commit`` the records under ``dirs`` carry (summary.json of runs and landscapes,
    robustness.json of each setting), for the committed-results rule."""
    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "git_commit" and isinstance(v, str):
                    yield v
                else:
                    yield from walk(v)
    out = set()
    for d in dirs:
        for f in (*Path(d).rglob("summary.json"), *Path(d).rglob("robustness.json")):
            try:
                out.update(walk(json.loads(f.read_text())))
            except (OSError, ValueError):
                continue  # a corrupt record: the report lists it
    return out


_SCALE = {"auto": None, "log": True, "linear": False}


def main(argv=None) -> int:
    """Entry of ``python -m analysis``: check the arguments (exit 2 on bad ones), write the report."""
    p = parser()
    args = p.parse_args(argv)
    missing = [str(d) for d in args.dirs if not d.is_dir()]
    if missing:
        print(f"analysis: not a folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    if args.out.exists() and not args.out.is_dir():
        p.error(f"--out: must be a folder (existing or new), {args.out} is a file")
    unwritable = paths.write_problem(args.out, folder=True)
    if unwritable:
        print(f"analysis: --out: cannot write the report into {args.out}: {unwritable}; "
              "give a writable folder (existing or new)", file=sys.stderr)
        return 2
    if args.bootstrap < 1:
        p.error(f"--bootstrap: must be an integer >= 1, got {args.bootstrap}")
    if args.jobs is not None and args.jobs < 1:
        p.error(f"--jobs: must be an integer >= 1, got {args.jobs}")
    parts = [g.strip() for g in args.at_generations.split(",") if g.strip()]
    if not all(g.isdigit() for g in parts):
        p.error(f"--at-generations: must be comma-separated integers >= 0 (e.g. 5,10,20), got {args.at_generations!r}")
    at_generations = tuple(int(g) for g in parts)
    refusal = dirty_results_refusal(args.out, recorded_commits(args.dirs), args.allow_dirty)
    if refusal:
        print(f"analysis: --out {refusal}", file=sys.stderr)
        return 2
    if args.references is not None and not args.references.is_file():
        print(f"analysis: --references: not a file: {args.references}", file=sys.stderr)
        return 2
    figure_problems = None if args.problems is None else [x.strip() for x in args.problems.split(",") if x.strip()]
    known = naming.packaged_methods()
    if args.baseline not in known:
        p.error(f"--baseline: unknown optimizer config {args.baseline!r}; allowed: {', '.join(known)}")
    statuses = (load.STATUS_COMPLETE, "running", "interrupted", "failed", "unknown") if args.include_incomplete else (
        load.STATUS_COMPLETE,)
    try:
        rep = report.build(args.dirs, args.out, statuses=statuses, baseline=args.baseline,
                           n_boot=args.bootstrap, seed=args.seed, evals_logx=_SCALE[args.evals_axis],
                           bsf_logy=_SCALE[args.bsf_yscale], where=args.where, at_generations=at_generations,
                           robust={"k": args.robust_k, "sigma": args.robust_sigma, "seed": args.robust_seed},
                           references=args.references, figure_problems=figure_problems,
                           jobs=report.default_jobs() if args.jobs is None else args.jobs)
    except query.QueryError as exc:
        print(f"analysis: --where: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. the disk filled up while writing: one line, not a traceback
        print(f"analysis: cannot write {exc.filename or args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    runs, left = rep.records.runs, rep.records.not_selected()
    print(f"analysis: {len(runs)} runs ({len(runs) - len(left)} used), "
          f"{len(rep.records.landscapes)} landscapes -> {args.out}")
    for _, r in left.iterrows():
        err = f": {r['error']}" if isinstance(r["error"], str) and r["error"] else ""
        print(f"  left out [{r['status']}] {r['label']} {r['problem']} seed={r['seed']} {r['path']}{err}")
    for where, what in rep.records.record_issues:
        print(f"  record issue: {where}: {what}")
    print(f"  wrote index.html, table.md, table.tex, runs.md, figures.md and {len(rep.figures)} figures"
          + (f"; skipped {len(rep.skipped)}" if rep.skipped else "")
          + (f"; FAILED {len(rep.failed)}: " + ", ".join(n for n, _ in rep.failed) if rep.failed else ""))
    if runs.empty:
        print("analysis: no run records found", file=sys.stderr)
        return 1
    return 1 if rep.failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
