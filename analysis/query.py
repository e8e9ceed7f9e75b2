"""SQL over every run's records, in place: ``python -m analysis.query "SQL" [DIRS ...] [--csv FILE]``.

DuckDB (no server, no database file, no cache) sees three tables built from the record folders
under DIRS (default ``outputs/``; folders are found by their files, as :mod:`analysis.load` does):

- ``runs``: one row per run folder: ``run_id`` (the folder), ``status``, ``error``, ``optimizer`` /
  ``objective`` (config names), ``seed``, ``generations`` (planned), ``generations_done``,
  ``final_bsf``, ``final_gap`` (L̄ − L*), ``time_s`` (median per generation), ``evaluations``,
  ``git_commit``, ``start_time``, ``end_time`` and every key of the run's flattened config as its
  own column (``optimizer.eta0``, ``objective.surrogate.angle_deg``, ...; from summary.json's
  ``config``, or ``.hydra/config.yaml`` for records written before summary.json carried it);
- ``generations``: ``run_id`` + every generations.csv column (DuckDB's ``read_csv`` on the files);
- ``population``: ``run_id`` + every population.csv column.

Dotted config keys may be written bare (``WHERE optimizer.eta0 = 0.3``, also ``r.optimizer.eta0``
after an alias): they are quoted for DuckDB before the query runs (DuckDB would read the bare
form as table ``optimizer``, column ``eta0``). Quoted identifiers and string literals are left
alone. The same tables are one Python call away for pandas users::

    from analysis import query
    t = query.tables(["outputs/multirun"])           # {"runs": ..., "generations": ..., "population": ...}
    df = query.sql("SELECT optimizer, avg(final_bsf) FROM runs GROUP BY 1", ["outputs"])

Why not DuckDB's ``read_json`` for ``runs``: summary.json holds nested, per-optimizer config
dicts whose keys differ between runs (``optimizer.eta0`` exists for SurGE only), and lists (``x0``)
beside scalars; flattening them here gives one stable column per key, with ``NULL`` where a run
lacks it. The CSVs are read by DuckDB directly.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import duckdb
import pandas as pd

from analysis import load

DEFAULT_DIRS = (Path("outputs"),)

# summary.json field -> runs column
SUMMARY_COLUMNS = {
    "status": "status", "error": "error", "optimizer": "optimizer", "objective": "objective", "seed": "seed",
    "generations": "generations", "generations_done": "generations_done", "final_bsf": "final_bsf",
    "final_population_gap": "final_gap", "median_time_per_generation_s": "time_s", "evaluations": "evaluations",
    "git_commit": "git_commit", "start_time": "start_time", "end_time": "end_time",
}


class QueryError(ValueError):
    """A query DuckDB refused (bad SQL, unknown column): one line for the user."""


# ---------------------------------------------------------------- the runs table


def _config_of(run_dir: Path, summary: dict) -> dict:
    cfg = summary.get("config")
    if isinstance(cfg, dict) and cfg:
        return cfg
    flat = load.flatten(load.read_config(run_dir))
    return {k: v for k, v in flat.items() if not k.startswith("hydra.")}


def _cell(value):
    """A value DuckDB can hold in a column: lists and dicts as JSON text."""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def _uniform(column: pd.Series) -> pd.Series:
    """Numbers stay numbers; a column mixing text and numbers (or booleans) becomes text."""
    kinds = {("num" if isinstance(v, (int, float)) and not isinstance(v, bool) else type(v).__name__)
             for v in column if v is not None and not (isinstance(v, float) and v != v)}
    if len(kinds) > 1:
        return column.map(lambda v: None if v is None or (isinstance(v, float) and v != v) else str(v))
    return column


def runs_frame(run_dirs) -> pd.DataFrame:
    """One row per run folder (see the module docstring); landscape and other tools' records excluded."""
    rows = []
    for run_dir in run_dirs:
        summary, problem = load.read_summary(run_dir)
        if str(summary.get("kind") or "run") != "run":
            continue
        row = {"run_id": str(run_dir)}
        row.update({col: summary.get(key) for key, col in SUMMARY_COLUMNS.items()})
        if not summary:
            row["status"] = "unknown" if (Path(run_dir) / load.GENERATIONS).is_file() else "no records"
            row["error"] = problem
        for key, value in _config_of(Path(run_dir), summary).items():
            if key in SUMMARY_COLUMNS.values() and row.get(key) is not None:
                continue  # seed, generations: the summary's value is the same one
            row[key] = _cell(value)
        if row.get("optimizer") is None:
            row["optimizer"] = row.get("optimizer.name")
        if row.get("objective") is None:
            row["objective"] = row.get("objective.name")
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["run_id", *SUMMARY_COLUMNS.values()] if not rows else None)
    for col in frame.columns:
        if frame[col].dtype == object:
            frame[col] = _uniform(frame[col])
    return frame


# ---------------------------------------------------------------- connection


def _csv_view(con, name: str, files: list[str]) -> None:
    if not files:
        con.execute(f"CREATE VIEW {name} AS SELECT NULL::VARCHAR AS run_id, NULL::BIGINT AS generation WHERE false")
        return
    listing = "[" + ", ".join("'" + f.replace("'", "''") + "'" for f in files) + "]"
    # ignore_errors: a run killed mid-write leaves a torn last line, which is skipped (as load.read_csv does)
    con.execute(
        f"CREATE VIEW {name} AS SELECT regexp_replace(filename, '/[^/]+$', '') AS run_id, * EXCLUDE (filename) "
        f"FROM read_csv({listing}, union_by_name = true, filename = true, ignore_errors = true, "
        f"nullstr = ['nan', 'NaN', ''])")


def connect(dirs=DEFAULT_DIRS) -> tuple[duckdb.DuckDBPyConnection, pd.DataFrame]:
    """An in-memory DuckDB connection with ``runs``, ``generations`` and ``population``; the runs frame."""
    run_dirs, _ = load.find_record_dirs(dirs)
    runs = runs_frame(run_dirs)
    ids = set(runs["run_id"]) if not runs.empty else set()
    con = duckdb.connect(":memory:")
    con.register("runs", runs)
    for name, file in (("generations", load.GENERATIONS), ("population", load.POPULATION)):
        files = [str(Path(rid) / file) for rid in sorted(ids) if (Path(rid) / file).is_file()
                 and (Path(rid) / file).stat().st_size > 0]
        _csv_view(con, name, files)
    return con, runs


# ---------------------------------------------------------------- dotted keys


_QUOTED = re.compile(r"('(?:[^']|'')*'|\"(?:[^\"]|\"\")*\")")


def quote_keys(text: str, keys) -> str:
    """Quote every bare dotted key of ``keys`` in ``text`` (outside string literals and quoted names):
    ``optimizer.eta0 = 0.3`` -> ``"optimizer.eta0" = 0.3``, ``r.optimizer.eta0`` -> ``r."optimizer.eta0"``."""
    dotted = sorted((k for k in keys if "." in k), key=len, reverse=True)
    if not dotted:
        return text
    pattern = re.compile(r"(?<![\w.\"])((?:[A-Za-z_]\w*\.)?)(" + "|".join(map(re.escape, dotted)) + r")(?![\w\"])")

    def fix(part: str) -> str:
        def one(m: re.Match) -> str:
            alias, key = m.group(1), m.group(2)
            if alias and (alias[:-1] + "." + key) in dotted:  # the "alias" is the key's own first part
                return f'"{alias}{key}"'
            return f'{alias}"{key}"'
        return pattern.sub(one, part)

    pieces = _QUOTED.split(text)
    return "".join(p if i % 2 else fix(p) for i, p in enumerate(pieces))


# ---------------------------------------------------------------- public calls


def sql(query: str, dirs=DEFAULT_DIRS) -> pd.DataFrame:
    """Run ``query`` over the records under ``dirs``; a pandas frame. Raises :class:`QueryError`."""
    con, runs = connect(dirs)
    try:
        return con.execute(quote_keys(query, runs.columns)).df()
    except duckdb.Error as exc:
        raise QueryError(str(exc).splitlines()[0]) from None
    finally:
        con.close()


def tables(dirs=DEFAULT_DIRS) -> dict[str, pd.DataFrame]:
    """The three tables as pandas frames: {"runs", "generations", "population"}."""
    con, runs = connect(dirs)
    try:
        return {"runs": runs, "generations": con.execute("SELECT * FROM generations").df(),
                "population": con.execute("SELECT * FROM population").df()}
    finally:
        con.close()


def select_run_ids(where: str, dirs=DEFAULT_DIRS) -> set[str]:
    """run_ids of the runs matching a SQL condition on ``runs`` (``optimizer.eta0 = 0.3``)."""
    return set(sql(f"SELECT run_id FROM runs WHERE {where}", dirs)["run_id"])


def restrict(records: load.Records, run_ids: set[str]) -> load.Records:
    """``records`` with only the runs in ``run_ids`` (every frame; landscapes are kept)."""
    keep = records.runs["run_id"].isin(run_ids)
    return load.Records(
        runs=records.runs[keep].reset_index(drop=True),
        generations=records.generations[records.generations["run_id"].isin(run_ids)].reset_index(drop=True),
        population=records.population[records.population["run_id"].isin(run_ids)].reset_index(drop=True),
        landscapes=records.landscapes, statuses=records.statuses, landscape_issues=records.landscape_issues)


# ---------------------------------------------------------------- command line


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis.query`` (SQL, folders, --csv, --max-rows)."""
    p = argparse.ArgumentParser(
        prog="python -m analysis.query",
        description="Run SQL (DuckDB) over the records of every run under the given folders. Tables: runs "
                    "(one row per run: status, config keys as columns such as optimizer.eta0, final_bsf, "
                    "final_gap, time_s, evaluations, git_commit, ...), generations and population (the CSVs, "
                    "with run_id). Dotted config keys may be written bare.",
        epilog='Example: python -m analysis.query "SELECT optimizer, optimizer.eta0, count(*) AS n, '
               'avg(final_bsf) FROM runs WHERE objective = \'mups\' GROUP BY ALL ORDER BY 4"')
    p.add_argument("sql", help="the query")
    p.add_argument("dirs", nargs="*", type=Path, default=list(DEFAULT_DIRS), metavar="DIRS",
                   help="folders to search for run records (default: outputs)")
    p.add_argument("--csv", type=Path, metavar="FILE", help="also write the result to FILE as CSV")
    p.add_argument("--max-rows", type=int, default=200, help="rows to print (default: %(default)s; the CSV has all)")
    return p


def main(argv=None) -> int:
    """Entry of ``python -m analysis.query``: run the SQL and print (and optionally save) the result."""
    args = parser().parse_args(argv)
    missing = [str(d) for d in args.dirs if not d.is_dir()]
    if missing:
        print(f"analysis.query: not a folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        result = sql(args.sql, args.dirs)
    except QueryError as exc:
        print(f"analysis.query: SQL error: {exc}", file=sys.stderr)
        return 2
    with pd.option_context("display.max_columns", None, "display.width", 200, "display.max_colwidth", 60):
        print(result.head(args.max_rows).to_string(index=False) if not result.empty else "(no rows)")
    if len(result) > args.max_rows:
        print(f"... {len(result) - args.max_rows} more rows (use --csv)")
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        result.to_csv(args.csv, index=False)
        print(f"analysis.query: {len(result)} rows -> {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
