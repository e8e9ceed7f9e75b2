"""``python -m analysis.export {coco,ioh} DIRS --out X``: run records in the field's own data formats.

- ``coco``: the BBOB runs (``objective=bbob``) as COCO's observer writes them (``.info`` + ``.dat`` /
  ``.tdat`` per function and dimension, one folder per method), for ``cocopp`` (:mod:`analysis.export_coco`).
- ``ioh``: every run, BBOB and MUPS alike, in IOHprofiler's format (IOHexperimenter's JSON + ``.dat``, one
  folder per method, one JSON per problem with a scenario per dimension), for IOHanalyzer and
  ``iohinspector`` (:mod:`analysis.export_ioh`).

Both read the records with :func:`analysis.load.load` (complete runs only) and give every candidate of
population.csv its exact evaluation index (:func:`export_runs.evaluation_index`): evaluations a generation spends
besides its candidates (a surrogate rollout at the mean) come before them, as the optimizers spend them
(``Optimizer.step``: ``_prepare`` before ``_ask``). Best-so-far values are over the candidates, as in
generations.csv's ``bsf``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis import export_coco, export_ioh, paths
from analysis.export_runs import ExportError, ExportRun, collect, evaluation_index, slug  # noqa: F401 (the exports' API)
from surge_bench.cli import CONFIG_ERROR_EXIT

FORMATS = ("coco", "ioh")


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis.export``."""
    p = argparse.ArgumentParser(
        prog="python -m analysis.export",
        description=("Export complete runs in the field's data formats. coco: the BBOB runs (objective=bbob) "
                     "as COCO's observer writes them (.info, .dat, .tdat per function and dimension, one folder "
                     "per method), read with cocopp (python -m cocopp X/*). ioh: every run (MUPS ones with their "
                     "raw f: unknown optimum) in IOHprofiler's JSON + .dat format, one folder per method, for "
                     "IOHanalyzer and iohinspector. Evaluations are each candidate's exact index, surrogate "
                     "rollouts counted; best-so-far is over the candidates, as in generations.csv."))
    p.add_argument("format", choices=FORMATS, help="coco (BBOB runs only) or ioh (every problem)")
    p.add_argument("dirs", nargs="+", type=Path, metavar="RUN_OR_SWEEP_DIRS", help="folders searched recursively")
    p.add_argument("--out", type=Path, required=True, help="folder to write the export into (created)")
    return p


def main(argv=None) -> int:
    """Entry of ``python -m analysis.export``: refuse bad input in one line (exit 2), else export."""
    args = parser().parse_args(argv)
    try:
        missing = [str(d) for d in args.dirs if not d.is_dir()]
        if missing:
            raise ExportError(f"RUN_OR_SWEEP_DIRS: not a folder: {', '.join(missing)}")
        problem = paths.write_problem(args.out, folder=True)
        if problem:
            raise ExportError(f"--out: {problem}")
        if args.out.is_dir() and any(args.out.iterdir()):
            raise ExportError(f"--out: {args.out} is not empty; give a new or empty folder")
        runs, skipped = collect(args.dirs)
        writer = export_coco if args.format == "coco" else export_ioh
        kept, left = writer.select(runs)
        if not kept:
            raise ExportError(f"RUN_OR_SWEEP_DIRS: no complete {writer.WHAT} under {', '.join(map(str, args.dirs))}"
                              f" ({len(runs)} complete runs of other problems, {len(skipped)} left out)")
        files = writer.write(kept, args.out)
    except ExportError as exc:
        print(f"analysis.export: {exc}", file=sys.stderr)
        return CONFIG_ERROR_EXIT
    for path, why in skipped + left:
        print(f"  left out {path}: {why}")
    print(f"analysis.export {args.format}: {len(kept)} runs -> {args.out} ({len(files)} files)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
