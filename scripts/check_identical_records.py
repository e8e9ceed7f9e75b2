"""Refactor check: the records of a fixed set of jobs are byte-identical at two commits.

    python scripts/check_identical_records.py [--base REF] [--jobs surge,cmaes,landscape] [--generations G] [--rtol R]
        [--set KEY=VALUE ...] [--now-set KEY=VALUE ...]

Runs, at the base commit (a temporary `git worktree`) and in the current working tree, the jobs of
issue 8's check — SurGE and CMA-ES on `mups` (seed 0, 50 generations) and the 32×32 `landscape.csv`
of `mups_slice` — and compares `generations.csv` (timing columns cut off with
`surge_bench.records.strip_timing`), `population.csv` and `landscape.csv` byte for byte. Exit 0
when all are identical, 1 otherwise (the first differing line is printed). Takes ~1 minute.
``--generations G`` runs G generations instead of 50; ``--rtol R`` (default 0: byte for byte) accepts
a file whose every CSV cell is equal as text or, as numbers, within R relative (the line structure,
the header and every non-numeric cell must still match); the report says which files needed it, and
for a file beyond it, which columns and by how much.
``--set`` adds a Hydra override to every job on both sides (e.g. ``objective/policy=reference`` when the
default changed between the commits); ``--now-set`` only to the working tree's side (a setting the base
does not have, e.g. ``objective.sim.compiled=false``).

Each side runs in its own tree (`cwd` and `PYTHONPATH` set to it, `--config-path` to its `conf/`),
so the installed copy of the project does not leak into the base side.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
JOBS = {
    "surge": ("surge_bench", ["optimizer=surge", "objective=mups", "seed=0", "generations=50",
                              "objective.threads=1"]),
    "cmaes": ("surge_bench", ["optimizer=cmaes", "objective=mups", "seed=0", "generations=50",
                              "objective.threads=1"]),
    "landscape": ("surge_bench.landscape", ["objective=mups_slice", "grid=32", "objective.threads=1"]),
}
FILES = {"surge_bench": ("generations.csv", "population.csv"), "surge_bench.landscape": ("landscape.csv",)}


def run_jobs(tree: Path, out: Path, jobs: list[str], generations: int | None = None,
             extra: list[str] = ()) -> None:
    """Run each job's entry from a source tree, writing its records under out/<job>; ``extra``: more
    Hydra overrides for every job."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    for job in jobs:
        module, overrides = JOBS[job]
        if generations is not None:
            overrides = [o if not o.startswith("generations=") else f"generations={generations}" for o in overrides]
        cmd = [sys.executable, "-m", module, f"--config-path={tree / 'conf'}", *overrides, *extra,
               f"hydra.run.dir={out / job}"]
        res = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"{job} failed in {tree}:\n{res.stderr[-2000:]}")


def read(path: Path) -> bytes:
    """A record file's bytes, with generations.csv's timing columns stripped."""
    from surge_bench.records import strip_timing

    return strip_timing(path) if path.name == "generations.csv" else path.read_bytes()


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def within(x: bytes, y: bytes, rtol: float) -> tuple[bool, float]:
    """(every CSV cell equal as text or as numbers within rtol relative, the largest relative difference)."""
    worst = column_differences(x, y)
    largest = max(worst.values(), default=0.0)
    return largest <= rtol, largest


def column_differences(x: bytes, y: bytes) -> dict[str, float]:
    """{column (the header's name): largest relative difference of its numeric cells} over the cells that
    differ; inf for a column whose differing cells are not both numbers, and under "(shape)" when the
    files' rows or widths differ."""
    import csv
    import io
    import math

    rx, ry = (list(csv.reader(io.StringIO(v.decode()))) for v in (x, y))
    if len(rx) != len(ry) or not rx:
        return {"(shape)": math.inf}
    header = rx[0]
    worst: dict[str, float] = {}
    for a, b in zip(rx, ry):
        if len(a) != len(b):
            return {"(shape)": math.inf}
        for i, (u, v) in enumerate(zip(a, b)):
            if u == v:
                continue
            name = header[i] if i < len(header) else str(i)
            fu, fv = _number(u), _number(v)
            if fu is None or fv is None:
                worst[name] = math.inf
                continue
            if math.isnan(fu) and math.isnan(fv):
                continue
            worst[name] = max(worst.get(name, 0.0), abs(fu - fv) / max(abs(fu), abs(fv)))
    return worst


def compare(a: Path, b: Path, jobs: list[str], rtol: float = 0.0) -> bool:
    """Compare two record folders file by file, printing the first differing line; True when identical
    (or, with rtol > 0, every cell within rtol relative)."""
    same = True
    for job in jobs:
        for name in FILES[JOBS[job][0]]:
            x, y = read(a / job / name), read(b / job / name)
            if x == y:
                print(f"identical  {job}/{name} ({len(x)} bytes)")
                continue
            if rtol > 0:
                ok, worst = within(x, y, rtol)
                if ok:
                    print(f"within rtol {rtol:g}  {job}/{name} (not byte-identical; largest relative difference {worst:.3g})")
                    continue
            same = False
            if rtol > 0:
                over = {k: v for k, v in column_differences(x, y).items() if v > rtol}
                print(f"beyond rtol {rtol:g}  {job}/{name}: " + ", ".join(f"{k} {v:.3g}" for k, v in
                                                                        sorted(over.items(), key=lambda kv: -kv[1])))
            for i, (lx, ly) in enumerate(zip(x.splitlines(), y.splitlines())):
                if lx != ly:
                    print(f"DIFFERENT  {job}/{name} line {i + 1}:\n  base: {lx[:200]!r}\n  now:  {ly[:200]!r}")
                    break
            else:
                print(f"DIFFERENT  {job}/{name}: {len(x.splitlines())} vs {len(y.splitlines())} lines")
    return same


def main() -> int:
    """Run the jobs on the base ref and on the working tree and compare their records; 0 when identical."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="HEAD", help="git ref to compare the working tree against (default HEAD)")
    ap.add_argument("--jobs", default=",".join(JOBS), help=f"comma-separated subset of {list(JOBS)}")
    ap.add_argument("--keep", default=None, help="copy both sides' records into this folder (base/, now/)")
    ap.add_argument("--generations", type=int, default=None, help="generations of the optimizer jobs (default 50)")
    ap.add_argument("--rtol", type=float, default=0.0,
                    help="accept numeric cells within this relative tolerance (default 0: byte-identical)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a Hydra override for every job on both sides (repeatable)")
    ap.add_argument("--now-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a Hydra override for every job of the working tree's side only (repeatable)")
    args = ap.parse_args()
    if args.generations is not None and args.generations < 1:
        print(f"check_identical_records: --generations: must be >= 1, got {args.generations}", file=sys.stderr)
        return 2
    if not args.rtol >= 0:
        print(f"check_identical_records: --rtol: must be >= 0, got {args.rtol}", file=sys.stderr)
        return 2
    jobs = [j for j in args.jobs.split(",") if j]
    bad = [j for j in jobs if j not in JOBS]
    if bad:
        print(f"check_identical_records: --jobs: unknown {bad}; allowed: {list(JOBS)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="identity_") as tmp:
        tmp = Path(tmp)
        base_tree = tmp / "base"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "-q", "--detach", str(base_tree), args.base],
                       check=True)
        try:
            run_jobs(base_tree, tmp / "out_base", jobs, args.generations, args.set)
            run_jobs(REPO, tmp / "out_now", jobs, args.generations, [*args.set, *args.now_set])
            same = compare(tmp / "out_base", tmp / "out_now", jobs, args.rtol)
            if args.keep:
                import shutil

                keep = Path(args.keep)
                shutil.copytree(tmp / "out_base", keep / "base", dirs_exist_ok=True)
                shutil.copytree(tmp / "out_now", keep / "now", dirs_exist_ok=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(base_tree)], check=False)
    print(("records identical" if args.rtol == 0 else f"records identical or within rtol {args.rtol:g}")
          if same else "records DIFFER")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
