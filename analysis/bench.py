"""``python -m analysis.bench [--runs 1000] [--problems 75] [--out FILE.json] [--keep DIR] [--jobs N]``:
the time of the whole analysis at scale, as a user runs it (issue 34: 1,000 runs over 75 problems
in <= 60 s on 2 cores).

One run, on the machine it runs on:

1. writes ``--runs`` synthetic BBOB-like run folders over ``--problems`` (function, dimension)
   problems (:mod:`analysis.synthetic_runs`), timed on its own (wall and CPU of this process);
2. runs ``python -m analysis RUNS --out REPORT`` as a child process, as a user would, and times it:
   wall clock, and the user and system CPU of the child and everything it waited for (its figure
   workers: ``resource.getrusage(RUSAGE_CHILDREN)``);
3. counts what the report wrote: per-problem figures (``bsf_*``, ``suite_ecdf_<problem>``, ...),
   suite-level figures (``suite_ecdf``, ``suite_cd``), others (``bias_*``), PDFs, and the suite
   files (``suite_table.md``, ``suite_ert.csv``, ...).

It prints a short table and writes everything as JSON (default
``outputs/bench/analysis_<timestamp>.json``) with the bar (``bar_s`` 60 s of wall clock), whether it
was met, and the machine's facts: cpu count, load average at start and end, git commit, versions.
Timings on a shared machine are noisy: the load average says how busy it was, and user + sys CPU is
what the analysis itself spent. The runs and the report are written into a temporary folder that is
removed afterwards, unless ``--keep DIR`` names a (new or empty) folder for them.

The bar is checked here, never by a timed test (tests/test_analysis_bench.py checks the fields).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from analysis import paths, synthetic_runs

BAR_S = 60.0  # issue 34: the whole analysis of 1,000 runs over 75 problems on 2 cores
SUITE_FIGURES = ("suite_ecdf", "suite_cd")  # the suite-level figures
PER_PROBLEM_PREFIXES = ("bsf_", "params_", "ecdf_", "terms_", "spring_", "suite_ecdf_")  # one figure per problem
SUITE_FILES = ("suite_table.md", "suite_targets.csv", "suite_runtimes.csv", "suite_ert.csv", "suite_ranks.csv",
               "suite_leaderboard.csv", "suite_cd.csv", "suite_recommendation.csv", "suite_ecdf.csv",
               "suite_ecdf_bands.csv")
DEFAULT_OUT_DIR = Path("outputs/bench")


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis.bench``."""
    p = argparse.ArgumentParser(prog="python -m analysis.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=1000, help="synthetic runs to analyse, >= 1 (default: %(default)s)")
    p.add_argument("--problems", type=int, default=75,
                   help=f"(function, dimension) problems they span, 1 to {synthetic_runs.MAX_PROBLEMS} "
                        "(default: %(default)s)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.json",
                   help=f"the JSON result (default: {DEFAULT_OUT_DIR}/analysis_<timestamp>.json)")
    p.add_argument("--keep", type=Path, default=None, metavar="DIR",
                   help="write the runs (DIR/runs) and the report (DIR/report) into this new or empty folder and "
                        "keep them (default: a temporary folder, removed afterwards)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="passed on to python -m analysis --jobs (default: its own default)")
    return p


def _cpu_children() -> tuple[float, float]:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime, r.ru_stime


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def count_outputs(report: Path) -> dict:
    """What a report folder holds: figures by kind (a figure is its PNG), PDFs, the suite files."""
    stems = sorted(p.stem for p in report.glob("*.png"))
    suite_level = [s for s in stems if s in SUITE_FIGURES]
    per_problem = [s for s in stems if s not in SUITE_FIGURES and s.startswith(PER_PROBLEM_PREFIXES)]
    return {"figures": len(stems), "per_problem_figures": len(per_problem), "suite_figures": len(suite_level),
            "other_figures": len(stems) - len(per_problem) - len(suite_level),  # bias_*, landscapes
            "pdfs": len(list(report.glob("*.pdf"))),
            "suite_files": [f for f in SUITE_FILES if (report / f).is_file()],
            "missing_suite_files": [f for f in SUITE_FILES if not (report / f).is_file()]}


def run_bench(runs: int, problems: int, work: Path, jobs: int | None = None) -> dict:
    """Generate the runs into ``work``/runs, time ``python -m analysis`` on them into ``work``/report;
    the result (without the machine's facts)."""
    from surge_bench.provenance import git_commit, versions

    runs_dir, report_dir = work / "runs", work / "report"
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    load_start = _loadavg()
    t0, c0 = time.perf_counter(), time.process_time()
    written = synthetic_runs.write_runs(runs_dir, runs, problems)
    generate = {"wall_s": round(time.perf_counter() - t0, 3), "cpu_s": round(time.process_time() - c0, 3)}
    command = [sys.executable, "-m", "analysis", str(runs_dir), "--out", str(report_dir)]
    if jobs is not None:
        command += ["--jobs", str(jobs)]
    u0, s0 = _cpu_children()
    t0 = time.perf_counter()
    child = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    u1, s1 = _cpu_children()
    outputs = count_outputs(report_dir)
    return {
        "kind": "analysis_bench",
        "runs": written,
        "problems": problems,
        "generate": generate,
        "command": " ".join(["python", *command[1:]]),
        "returncode": child.returncode,
        "wall_s": round(wall, 3),
        "user_s": round(u1 - u0, 3),
        "sys_s": round(s1 - s0, 3),
        "cpu_s": round((u1 - u0) + (s1 - s0), 3),
        "bar_s": BAR_S,
        "met": child.returncode == 0 and wall <= BAR_S and not outputs["missing_suite_files"],
        **outputs,
        "stdout_tail": child.stdout.strip().splitlines()[-3:],
        "stderr_tail": child.stderr.strip().splitlines()[-5:],
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
        "loadavg_start": load_start,
        "loadavg_end": _loadavg(),
        "started": started,
        "machine": f"{platform.node()}: {platform.platform()}, {platform.machine()}",
        "git_commit": git_commit(),
        "versions": versions(),
    }


def table(result: dict) -> str:
    """The short table printed at the end."""
    rows = [("runs / problems", f"{result['runs']} / {result['problems']}"),
            ("generate (wall, cpu)", f"{result['generate']['wall_s']:.1f} s, {result['generate']['cpu_s']:.1f} s"),
            ("analysis wall", f"{result['wall_s']:.1f} s (bar {result['bar_s']:g} s: "
                              f"{'met' if result['met'] else 'NOT met'})"),
            ("analysis user + sys", f"{result['user_s']:.1f} + {result['sys_s']:.1f} = {result['cpu_s']:.1f} s"),
            ("figures (per problem, suite, other; pdf)",
             f"{result['per_problem_figures']}, {result['suite_figures']}, {result['other_figures']}; "
             f"{result['pdfs']}"),
            ("suite files", f"{len(result['suite_files'])} of {len(SUITE_FILES)}"),
            ("cpus, load average start -> end", f"{result['cpu_count']}, {result['loadavg_start']} -> "
                                                f"{result['loadavg_end']}"),
            ("exit status", str(result["returncode"]))]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def main(argv=None) -> int:
    """Entry of ``python -m analysis.bench``: check the arguments (exit 2 on bad ones), run, write JSON."""
    p = parser()
    args = p.parse_args(argv)
    bad = synthetic_runs.check(args.runs, args.problems)
    if bad:
        p.error(bad)
    if args.jobs is not None and args.jobs < 1:
        p.error(f"--jobs: must be an integer >= 1, got {args.jobs}")
    stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    out = args.out or DEFAULT_OUT_DIR / f"analysis_{stamp}.json"
    problem = paths.write_problem(out, folder=False)
    if problem:
        print(f"analysis.bench: --out: cannot write {out}: {problem}", file=sys.stderr)
        return 2
    if args.keep is not None:
        if args.keep.exists() and (not args.keep.is_dir() or any(args.keep.iterdir())):
            print(f"analysis.bench: --keep: {args.keep} must be a new or empty folder", file=sys.stderr)
            return 2
        problem = paths.write_problem(args.keep, folder=True)
        if problem:
            print(f"analysis.bench: --keep: cannot write into {args.keep}: {problem}", file=sys.stderr)
            return 2
    work = args.keep if args.keep is not None else Path(tempfile.mkdtemp(prefix="analysis_bench_"))
    try:
        work.mkdir(parents=True, exist_ok=True)
        result = run_bench(args.runs, args.problems, work, args.jobs)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    result["kept"] = str(args.keep) if args.keep is not None else None
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(table(result))
    print(f"analysis.bench: wrote {out}")
    if result["returncode"] != 0:
        print("analysis.bench: python -m analysis failed:\n  " + "\n  ".join(result["stderr_tail"]), file=sys.stderr)
        return 1
    return 0


def cli() -> None:
    """Console script ``surge-bench-analysis-bench``."""
    raise SystemExit(main())


if __name__ == "__main__":
    raise SystemExit(main())
