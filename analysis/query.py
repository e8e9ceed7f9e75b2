"""SQL over every run's records, in place: ``python -m analysis.query "SQL" [DIRS ...] [--csv FILE]``.

DuckDB (no server, no database file, no cache) sees three tables built from the record folders
under DIRS (default ``outputs/``; folders are found by their files, as :mod:`analysis.load` does):

- ``runs``: one row per run folder: ``run_id`` (the folder), ``status`` and ``error`` (as
  ``python -m analysis`` gives them: a dead ``running`` run is ``interrupted``), ``optimizer`` /
  ``objective`` (config names), ``seed``, ``generations`` (planned), ``generations_done``,
  ``final_bsf``, ``final_gap`` (L̄ − L*), ``time_s`` (median per generation), ``evaluations``,
  ``git_commit``, ``start_time``, ``end_time`` and every key of the run's flattened config as its
  own column (``optimizer.eta0``, ``objective.surrogate.angle_deg``, ...; from summary.json's
  ``config``, or ``.hydra/config.yaml`` for records written before summary.json carried it);
- ``generations``: ``run_id`` + every generations.csv column;
- ``population``: ``run_id`` + every population.csv column.

Damaged records never take the database down. Every run's CSVs are read and checked by the
analysis's own reader (:func:`analysis.load.read_run`: torn last rows dropped; a cut or garbage
header, a non-numeric cell, a wrong field count or generations out of order make the run corrupt),
so the query and ``python -m analysis`` see the same rows. A corrupt run keeps one row in ``runs``
(``status`` ``corrupt``, ``error`` naming the file and the reason, no other values), has no rows in
``generations`` / ``population``, and is listed on stderr, one line each. The column types are
therefore explicit and per column, not per file: every CSV column is a number (BIGINT / DOUBLE,
``nan`` is NULL) except ``reason`` (VARCHAR); one bad cell drops its run, never turns a column into
text for every run.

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
lacks it. The CSVs are checked by load's reader and handed to DuckDB as the frames it returns
(one reader, one set of damage rules; DuckDB's own ``read_csv`` would sniff types per file and
abort the whole view on one garbage file).
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import duckdb
import pandas as pd

from analysis import load, paths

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


def _run_row(run_dir: Path, summary: dict, problem: str | None) -> dict:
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
    return row


def read_records(run_dirs) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, list[tuple[str, str]]]:
    """(runs, generations, population, damaged) of the run folders (see the module docstring).

    Landscape and other tools' records are left out; ``damaged`` is [(run folder, reason)] of the
    corrupt runs, which keep one ``runs`` row with status ``corrupt`` and no CSV rows."""
    rows, gens, pops, damaged = [], [], [], []
    for run_dir in run_dirs:
        try:
            summary, problem = load.read_summary(run_dir)
            if str(summary.get("kind") or "run") != "run":
                continue
            checked, g, p, _ = load.read_run(Path(run_dir))
            row = _run_row(Path(run_dir), summary, problem)
            row.update(status=checked["status"], error=checked["error"])  # the analysis's word for it
        except load.CorruptRecord as exc:
            damaged.append((str(run_dir), str(exc)))
            rows.append({"run_id": str(run_dir), "status": "corrupt", "error": str(exc)})
            continue
        rows.append(row)
        gens += [g.assign(run_id=row["run_id"])] if not g.empty else []
        pops += [p.assign(run_id=row["run_id"])] if not p.empty else []
    frame = pd.DataFrame(rows, columns=["run_id", *SUMMARY_COLUMNS.values()] if not rows else None)
    for col in frame.columns:
        if frame[col].dtype == object:
            frame[col] = _uniform(frame[col])
    return frame, _csv_frame(gens), _csv_frame(pops), damaged


def runs_frame(run_dirs) -> pd.DataFrame:
    """One row per run folder (see the module docstring); landscape and other tools' records excluded."""
    return read_records(run_dirs)[0]


def _csv_frame(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """The checked CSV frames of every run as one, ``run_id`` first (an empty frame keeps the key columns)."""
    if not frames:
        return pd.DataFrame({"run_id": pd.Series(dtype=str), "generation": pd.Series(dtype="int64")})
    frame = pd.concat(frames, ignore_index=True)
    return frame[["run_id", *[c for c in frame.columns if c != "run_id"]]]


# ---------------------------------------------------------------- connection


def connect(dirs=DEFAULT_DIRS, damaged: list | None = None) -> tuple[duckdb.DuckDBPyConnection, pd.DataFrame]:
    """An in-memory DuckDB connection with ``runs``, ``generations`` and ``population``; the runs frame.

    ``damaged``, when given, receives (run folder, reason) for every corrupt run left out of the CSV views."""
    run_dirs, _ = load.find_record_dirs(dirs)
    runs, generations, population, bad = read_records(run_dirs)
    if damaged is not None:
        damaged.extend(bad)
    con = duckdb.connect(":memory:")
    con.register("runs", runs)
    con.register("generations", generations)
    con.register("population", population)
    con.execute("SET enable_external_access = false")  # read-only: no COPY ... TO, no file read or write
    con.execute("SET lock_configuration = true")  # and no SET that turns it back on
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


EXAMPLE = "SELECT optimizer, count(*) FROM runs GROUP BY 1"
#: DuckDB statement types that only read (duckdb.StatementType names)
READ_ONLY = ("SELECT", "EXPLAIN")


def sql(query: str, dirs=DEFAULT_DIRS, damaged: list | None = None) -> pd.DataFrame:
    """Run ``query`` over the records under ``dirs``; a pandas frame. Raises :class:`QueryError`.

    ``damaged``, when given, receives (run folder, reason) of the corrupt runs left out."""
    if not isinstance(query, str) or not query.strip():
        raise QueryError(f"the SQL is empty; give one statement that returns rows, e.g. {EXAMPLE!r}")
    con, runs = connect(dirs, damaged)
    try:
        kinds = [st.type.name for st in con.extract_statements(query)]
        writes = [k for k in kinds if k not in READ_ONLY]
        if writes:
            raise QueryError(f"analysis.query is read-only: {writes[0]} statements are refused; give one SELECT "
                             f"statement, e.g. {EXAMPLE!r}")
        result = con.execute(quote_keys(query, runs.columns))
        if result is None or result.description is None:
            raise QueryError(f"the SQL returns no rows (only comments, or not a query); give one statement "
                             f"that returns rows, e.g. {EXAMPLE!r}")
        return result.df()
    except duckdb.Error as exc:
        raise QueryError(str(exc).splitlines()[0]) from None
    finally:
        con.close()


def tables(dirs=DEFAULT_DIRS, damaged: list | None = None) -> dict[str, pd.DataFrame]:
    """The three tables as pandas frames: {"runs", "generations", "population"} (``damaged``: as :func:`sql`)."""
    con, runs = connect(dirs, damaged)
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
        landscapes=records.landscapes, statuses=records.statuses, landscape_issues=records.landscape_issues,
        record_issues=records.record_issues)


# ---------------------------------------------------------------- command line


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (no usage block), exit 2."""

    def error(self, message: str):
        self.exit(2, f"analysis.query: {message}\n")


def _max_rows(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis.query`` (SQL, folders, --csv, --max-rows)."""
    p = _Parser(
        prog="python -m analysis.query",
        description="Run SQL (DuckDB) over the records of every run under the given folders. Tables: runs "
                    "(one row per run: status, config keys as columns such as optimizer.eta0, final_bsf, "
                    "final_gap, time_s, evaluations, git_commit, ...), generations and population (the CSVs, "
                    "with run_id). Dotted config keys may be written bare. Corrupt runs (a damaged CSV or "
                    "summary.json) are listed on stderr, have status 'corrupt' in runs and no CSV rows.",
        epilog='Example: python -m analysis.query "SELECT optimizer, optimizer.eta0, count(*) AS n, '
               'avg(final_bsf) FROM runs WHERE objective = \'mups\' GROUP BY ALL ORDER BY 4"')
    p.add_argument("sql", help="the query")
    p.add_argument("dirs", nargs="*", type=Path, default=list(DEFAULT_DIRS), metavar="DIRS",
                   help="folders to search for run records (default: outputs)")
    p.add_argument("--csv", type=Path, metavar="FILE", help="also write the result to FILE as CSV")
    p.add_argument("--max-rows", type=_max_rows, default=200,
                   help="rows to print, an integer >= 0 (default: %(default)s; the CSV has all)")
    return p


def main(argv=None) -> int:
    """Entry of ``python -m analysis.query``: run the SQL and print (and optionally save) the result."""
    args = parser().parse_args(argv)
    missing = [str(d) for d in args.dirs if not d.is_dir()]
    if missing:
        print(f"analysis.query: not a folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    problem = paths.write_problem(args.csv, folder=False) if args.csv else None
    if problem:
        print(f"analysis.query: --csv: cannot write {args.csv}: {problem}", file=sys.stderr)
        return 2
    damaged: list[tuple[str, str]] = []
    try:
        result = sql(args.sql, args.dirs, damaged)
    except QueryError as exc:
        print(f"analysis.query: SQL error: {exc}", file=sys.stderr)
        return 2
    finally:
        for where, why in damaged:
            print(f"analysis.query: left out corrupt run {where}: {why}", file=sys.stderr)
    with pd.option_context("display.max_columns", None, "display.width", 200, "display.max_colwidth", 60):
        print(result.head(args.max_rows).to_string(index=False) if not result.empty else "(no rows)")
    if len(result) > args.max_rows:
        print(f"... {len(result) - args.max_rows} more rows (use --csv)")
    if args.csv:
        try:
            args.csv.parent.mkdir(parents=True, exist_ok=True)
            result.to_csv(args.csv, index=False)
        except OSError as exc:
            print(f"analysis.query: --csv: cannot write {args.csv}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        print(f"analysis.query: {len(result)} rows -> {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
