"""Find run records under some folders and read them into tidy pandas frames.

A folder is a record folder because of the files it holds (docs/records.md), never because of
its name: ``landscape.csv`` makes a landscape record; ``summary.json`` or ``generations.csv``
makes an optimisation run; a bare ``.hydra/config.yaml`` is a job that wrote nothing yet (it is
listed, with status ``no records``). Every run found appears in ``Records.runs`` whatever its
status; the statistics use ``Records.selected()`` (complete runs by default).

Labels: ``method`` is summary.json's ``optimizer`` (the config name, e.g. ``surge_nodecay``),
falling back to ``optimizer.name`` of ``.hydra/config.yaml``; ``objective`` likewise. Runs whose
configs differ in other keys are told apart by :func:`split_configs` (pure, on flat configs):

- **problem**: keys under ``objective.`` that differ between runs of one objective (all methods
  pooled) define the problem a run solves, e.g. ``rosenbrock (surrogate.angle_deg=30)``
  (``problem_variant`` is the part in brackets, ``problem_config`` the {key: value} it stands
  for). Every problem is a facet of the report: its own table, figures, ECDF targets and
  p-values against CMA-ES on the same problem.
Bad records never stop the loader: a torn or short last CSV row (a run killed mid-write) is
dropped and reported; a folder with an unreadable file (invalid YAML, a summary.json that is not
an object, a CSV cut inside its header or whose header is garbage, non-numeric cells, generation
numbers that are not 0, 1, 2, ... as when two runs wrote into one folder) becomes one row with
status ``corrupt`` naming the file and the reason (a header with no rows is a run without
generations: ``unreadable`` when its summary says ``complete``);
a ``running`` record whose writer is gone (stale heartbeat, dead pid) has status
``interrupted``; sweeps with a ``multirun.yaml`` are checked against their plan (planned jobs
without records, runs with more generations than planned: status ``over-long``). All of these
are in ``Records.record_issues`` and runs.md.

- **variant**: every other key (``optimizer.*``, ``generations``, ``record.*``, ...; seed and
  ``hydra.*`` excluded, see :data:`IGNORED_KEYS`) that differs between runs of one
  (objective, method) makes a method variant, e.g. ``SurGE (eta0=0.3)``.
"""
from __future__ import annotations

import functools
import io
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from omegaconf import OmegaConf
from tqdm import tqdm

from analysis import naming
from surge_bench.records import (  # the record format's home; names kept here for the analysis' callers
    GENERATIONS,
    LANDSCAPE,
    POPULATION,
    SUMMARY,
    CorruptRecord,
    find_record_dirs,
    job_key,
    live_status,
    load_plan,
    read_scores,
    read_summary,
)
from surge_bench.records import read_config as _records_read_config
from surge_bench.records import read_csv as _records_read_csv
from surge_bench.records.reading import HYDRA_CONFIG, TEXT_COLUMNS
from surge_bench.run_dir import HASH_EXCLUDED

# Config keys that never make a variant: the seed (it is what varies across repetitions),
# anything Hydra adds, and the keys that do not change records (run_dir.HASH_EXCLUDED: the
# resume / overwrite switches, objective.threads; a job skipped under resume=true keeps the
# config of the sweep that ran it). A key matches when it equals an entry or its last dotted part does.
IGNORED_KEYS = ("seed",)
IGNORED_PREFIXES = ("hydra", "optimizer.display", *HASH_EXCLUDED)  # display metadata is presentation

STATUS_COMPLETE = "complete"



@dataclass
class Landscape:
    """A landscape record: a grid over two parameters (landscape.csv) and where it came from."""

    path: Path
    objective: str  # objective config name ("" when the record does not say)
    params: tuple[str, str]
    frame: pd.DataFrame
    config: dict = field(default_factory=dict)  # flat .hydra/config.yaml (matches it to a problem)


@dataclass
class Records:
    """Everything loaded. Frames are tidy: one row per run, per run × generation, per candidate."""

    runs: pd.DataFrame  # one row per run folder, every status
    generations: pd.DataFrame  # run_id + generations.csv columns
    population: pd.DataFrame  # run_id + population.csv columns
    landscapes: list[Landscape] = field(default_factory=list)
    statuses: tuple[str, ...] = (STATUS_COMPLETE,)
    landscape_issues: list[tuple[str, str]] = field(default_factory=list)  # (folder, why unusable)
    record_issues: list[tuple[str, str]] = field(default_factory=list)  # (file or folder, what is wrong)

    def selected(self, statuses: tuple[str, ...] | None = None) -> "Records":
        """The records of runs whose status is in ``statuses`` (default: the loader's choice)."""
        statuses = statuses or self.statuses
        keep = self.runs[self.runs["status"].isin(statuses)]
        ids = set(keep["run_id"])
        return Records(
            runs=keep.reset_index(drop=True),
            generations=self.generations[self.generations["run_id"].isin(ids)].reset_index(drop=True),
            population=self.population[self.population["run_id"].isin(ids)].reset_index(drop=True),
            landscapes=self.landscapes,
            statuses=statuses,
            landscape_issues=self.landscape_issues,
            record_issues=self.record_issues,
        )

    def not_selected(self) -> pd.DataFrame:
        """Runs left out of the statistics (failed, running, unreadable, ...), for runs.md."""
        return self.runs[~self.runs["status"].isin(self.statuses)].reset_index(drop=True)


# ---------------------------------------------------------------- discovery




# ---------------------------------------------------------------- one folder


def flatten(mapping, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}; lists are kept as values."""
    out = {}
    for key, value in (mapping or {}).items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _cfg_get(cfg: dict, dotted: str):
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _first(*values):
    for value in values:
        if value is not None and not (isinstance(value, float) and math.isnan(value)) and value != "":
            return value
    return None


# ---------------------------------------------------------------- fast readers, same results
# surge_bench.records reads every record file defensively (each CSV parsed by the csv module and
# written again before pandas reads it; each config through OmegaConf): 6-10 ms a run, most of a
# 1,000-run report's loading. For the files that need none of that care the readers below give
# the same frames and dicts directly and hand everything else to surge_bench.records
# (tests/test_analysis_bench.py holds both to each other).

CSV_FIELD_LIMIT = 131_072  # csv's default field_size_limit: longer lines go the careful way


def read_csv(path: Path, notes: list[str] | None = None, key: str | None = None) -> pd.DataFrame:
    """:func:`surge_bench.records.read_csv`, read straight by pandas when the file is plainly
    well-formed (newline-terminated, no quotes, carriage returns, NUL bytes or blank lines, every
    row with the header's field count, a header of distinct non-empty names with ``key``, at least
    one row, every column but the text columns numeric): then the csv module's round trip there
    writes back the very same text, so pandas reads the same bytes. Anything else goes the careful
    way (torn rows dropped and noted, CorruptRecord with the reason)."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return _records_read_csv(path, notes, key)
    frame = _plain_csv(text, key)
    return _records_read_csv(path, notes, key) if frame is None else frame


def _plain_csv(text: str, key: str | None) -> pd.DataFrame | None:
    """The frame of a plainly well-formed record CSV (:func:`read_csv`), None for any other."""
    if (not text.endswith("\n") or "\n\n" in text or any(c in text for c in ('"', "\r", "\x00"))
            or text.startswith("\n")):
        return None
    head, _, body = text.partition("\n")
    header = head.split(",")
    if (len(header) < 2 or not body or any(not c.strip() for c in header) or len(set(header)) != len(header)
            or (key is not None and key not in header)):
        return None
    rows = body.count("\n")
    if body.count(",") != rows * (len(header) - 1) or len(text) > CSV_FIELD_LIMIT and max(
            map(len, text.split("\n"))) >= CSV_FIELD_LIMIT:
        return None
    if any(line.count(",") != len(header) - 1 for line in body[:-1].split("\n")):
        return None
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (ValueError, pd.errors.ParserError):
        return None
    if len(frame) != rows or any(not (c in TEXT_COLUMNS or pd.api.types.is_numeric_dtype(dtype))
                                 for c, dtype in frame.dtypes.items()):
        return None
    return frame


@functools.cache
def _yaml_loader():
    """OmegaConf's YAML loader (its float rule, no timestamps, duplicate keys refused) on libyaml's
    C parser; None without libyaml."""
    if not getattr(yaml, "__with_libyaml__", False):
        return None
    from omegaconf._utils import get_yaml_loader

    omega = get_yaml_loader()

    class Loader(yaml.CSafeLoader):
        yaml_implicit_resolvers = {k: list(v) for k, v in omega.yaml_implicit_resolvers.items()}
        yaml_constructors = dict(omega.yaml_constructors)

        def construct_mapping(self, node, deep=False):
            keys = set()
            for key_node, _ in node.value:
                if key_node.tag != yaml.resolver.BaseResolver.DEFAULT_SCALAR_TAG:
                    continue
                if key_node.value in keys:
                    raise yaml.constructor.ConstructorError("while constructing a mapping", node.start_mark,
                                                            f"found duplicate key {key_node.value}",
                                                            key_node.start_mark)
                keys.add(key_node.value)
            return super().construct_mapping(node, deep=deep)

    return Loader


def _plain(value) -> bool:
    """A YAML value OmegaConf keeps as it is: str, int, float, bool and None in lists and str-keyed dicts."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (str, int, float, bool))


def read_config(run_dir: Path) -> dict:
    """:func:`surge_bench.records.read_config`, parsed by libyaml with OmegaConf's rules when the file
    has no interpolation (``${``) and holds only plain values, a mapping of them: then OmegaConf
    would return the same dict. Anything else (interpolations, damage, tags) goes through OmegaConf."""
    path = Path(run_dir) / HYDRA_CONFIG
    loader = _yaml_loader()
    if loader is not None and path.is_file():
        try:
            text = path.read_text()
            if "${" not in text and "\\" not in text:
                data = yaml.load(text, Loader=loader)  # noqa: S506 - a safe loader (CSafeLoader)
                if isinstance(data, dict) and data and _plain(data):
                    return data
        except (OSError, ValueError, yaml.YAMLError):
            pass
    return _records_read_config(run_dir)


def _params_from_columns(columns) -> list[str]:
    return [c[len("mean_"):] for c in columns if c.startswith("mean_")]


def read_run(run_dir: Path, notes: list[str] | None = None) -> tuple[dict, pd.DataFrame, pd.DataFrame, dict]:
    """(run row, generations, population, flat config) of one run folder; CorruptRecord if unusable.

    ``notes`` collects what was repaired on the way (dropped torn rows)."""
    summary, problem = read_summary(run_dir)
    cfg = read_config(run_dir)
    gens = read_csv(run_dir / GENERATIONS, notes, key="generation")
    pop = read_csv(run_dir / POPULATION, notes, key="generation")
    if not gens.empty and "generation" in gens and list(gens["generation"]) != list(range(len(gens))):
        raise CorruptRecord(f"{GENERATIONS}: generation column is not 0, 1, 2, ... "
                            f"({len(gens)} rows; two runs writing into one folder?)")
    error = summary.get("error") or (problem if not summary else None)
    if summary:
        status, why = live_status(summary)
        error = error or why
    elif not gens.empty:
        status = "unknown"
    else:
        status = "no records"
    if status == STATUS_COMPLETE and gens.empty:  # never let a complete run vanish from the statistics
        status, error = "unreadable", f"status complete but {GENERATIONS} is missing or empty"
    planned = _first(summary.get("generations"), cfg.get("generations"))
    if isinstance(planned, (int, float)) and len(gens) > planned:
        status, error = "over-long", f"{len(gens)} generations recorded, {int(planned)} planned"
    seed = _first(summary.get("seed"), cfg.get("seed"))
    params = summary.get("params") or _params_from_columns(gens.columns)
    info = summary.get("objective_info") or {}  # units, labels, cost terms: objectives.base.Objective.describe
    units = summary.get("units") or info.get("units") or [""] * len(params)
    naming.register_params(params, units, info.get("labels") or ())
    naming.register_terms(info.get("cost_terms") or ())
    row = {
        "run_id": str(run_dir),
        "path": str(run_dir),
        "status": status,
        "kind": str(summary.get("kind") or "run"),
        "error": error,
        "method": str(_first(summary.get("optimizer"), _cfg_get(cfg, "optimizer.name")) or "unknown"),
        "objective": str(_first(summary.get("objective"), _cfg_get(cfg, "objective.name")) or "unknown"),
        "seed": int(seed) if seed is not None else np.nan,
        "generations_planned": planned,
        "generations_done": int(len(gens)) if not gens.empty else int(summary.get("generations_done") or 0),
        "params": tuple(params),
        "units": tuple(units),
        "best_design": summary.get("best_design") or {},
        "summary_final_bsf": summary.get("final_bsf"),
        "git_commit": summary.get("git_commit"),
        "issues": "; ".join(notes or []),
        "f_opt": _known_optimum(summary),
        "display": _first(summary.get("display"), _cfg_get(cfg, "optimizer.display")),
    }
    return row, gens, pop, flatten(cfg)


def corrupt_row(run_dir: Path, reason: str) -> dict:
    """The run row of a folder whose records cannot be read (listed, never used)."""
    return {"run_id": str(run_dir), "path": str(run_dir), "status": "corrupt", "kind": "run", "error": reason,
            "method": "unknown", "objective": "unknown", "seed": np.nan, "generations_planned": None,
            "generations_done": 0, "params": (), "units": (), "best_design": {}, "summary_final_bsf": None,
            "git_commit": None, "issues": reason}


def plan_issues(run_dirs: list[Path]) -> list[tuple[str, str]]:
    """Planned jobs without records, for every sweep (a folder with multirun.yaml) above the runs."""
    issues = []
    sweeps = sorted({d.parent for d in run_dirs if (d.parent / "multirun.yaml").is_file()
                     and "overrides:" in (d.parent / "multirun.yaml").read_text(errors="replace")})
    for sweep in sweeps:
        try:
            plan = load_plan(sweep)
        except Exception as exc:  # noqa: BLE001 - a damaged multirun.yaml is itself an issue
            issues.append((str(sweep / "multirun.yaml"), f"plan unreadable ({type(exc).__name__}: {exc})"))
            continue
        found = set()
        for d in run_dirs:
            overrides = d / ".hydra" / "overrides.yaml"
            if d.parent == sweep and overrides.is_file() and any((d / f).is_file() for f in (SUMMARY, GENERATIONS)):
                try:
                    found.add(job_key(OmegaConf.to_container(OmegaConf.load(overrides))))
                except Exception as exc:  # noqa: BLE001 - the job then counts as missing, with the reason
                    issues.append((str(d), f".hydra/overrides.yaml unreadable ({type(exc).__name__})"))
        missing = [job for job in plan if job_key(job) not in found]
        for num, job in enumerate(plan):
            if job in missing:
                issues.append((str(sweep), f"planned job {num} ({' '.join(job)}) has no records"))
    return issues


def _known_optimum(summary: dict) -> float:
    """f* from the objective's own description (synthetic landscapes, BBOB: 0); NaN where unknown (MUPS)."""
    info = summary.get("objective_info") or {}
    value = info.get("f_opt") if isinstance(info, dict) else None
    try:
        return float(value) if value is not None else np.nan
    except (TypeError, ValueError):
        return np.nan


def read_landscape(land_dir: Path) -> Landscape:
    """Read a landscape record (landscape.csv, summary, config) into a :class:`Landscape`."""
    frame = read_csv(land_dir / LANDSCAPE)
    summary, _ = read_summary(land_dir)
    cfg = read_config(land_dir)
    params = [c for c in frame.columns if f"x_{c}" in frame.columns]
    if len(params) != 2:
        raise ValueError(f"{land_dir / LANDSCAPE}: expected 2 parameters with x_<p> columns, found {params}")
    objective = str(_first(summary.get("objective"), _cfg_get(cfg, "objective.name")) or "")
    names = summary.get("params") or params
    naming.register_params(names, summary.get("units") or (), summary.get("labels") or ())
    return Landscape(path=land_dir, objective=objective, params=(params[0], params[1]), frame=frame,
                     config=flatten(cfg))


# ---------------------------------------------------------------- problems and variants

PROBLEM_PREFIX = "objective."  # config keys below this prefix define the problem, not the method


def _ignored(key: str) -> bool:
    last = key.rsplit(".", 1)[-1]
    return key in IGNORED_KEYS or last in IGNORED_KEYS or any(
        key == p or key.startswith(p + ".") for p in IGNORED_PREFIXES)


def _is_problem_key(key: str) -> bool:
    return key.startswith(PROBLEM_PREFIX)


def _text(value) -> str:
    return "unset" if value is _MISSING else (f"{value:g}" if isinstance(value, float) else str(value))


_MISSING = object()


def _differing(configs: dict[str, dict], ids: list[str], keep) -> list[str]:
    """Sorted keys (passing ``keep``) with two present, unequal values among the runs ``ids``.

    A run whose config lacks a key (e.g. a job that wrote only part of it) does not make the key
    differ; only two present, unequal values do."""
    keys = sorted({k for rid in ids for k in configs.get(rid, {}) if keep(k) and not _ignored(k)})
    return [k for k in keys if len({repr(configs[rid][k]) for rid in ids if k in configs.get(rid, {})}) > 1]


def _members(groups: dict[str, object]) -> dict[object, list[str]]:
    members: dict[object, list[str]] = {}
    for run_id, key in groups.items():
        members.setdefault(key, []).append(run_id)
    return members


def variant_labels(configs: dict[str, dict], groups: dict[str, tuple],
                   exclude=lambda key: key.startswith(PROBLEM_PREFIX)) -> dict[str, str]:
    """run_id -> method-variant label from the config keys that differ inside its (objective, method) group.

    ``configs`` maps run_id to a flat config; ``groups`` maps run_id to its group key. Keys for
    which ``exclude`` is true (by default the ``objective.*`` keys: they define the problem, see
    :func:`problem_configs`) never make a variant. Keys are shown by their last dotted part
    unless two differing keys share it.
    """
    out = {run_id: "" for run_id in groups}
    for ids in _members(groups).values():
        if len(ids) < 2:
            continue
        differing = _differing(configs, ids, lambda k: not exclude(k))
        if not differing:
            continue
        short = [k.rsplit(".", 1)[-1] for k in differing]
        names = [s if short.count(s) == 1 else k for s, k in zip(short, differing)]
        for rid in ids:
            cfg = configs.get(rid, {})
            out[rid] = ", ".join(f"{n}={_text(cfg.get(k, _MISSING))}" for n, k in zip(names, differing))
    return out


def problem_configs(configs: dict[str, dict], objectives: dict[str, str]) -> dict[str, dict]:
    """run_id -> {key: value} of the ``objective.*`` keys that differ between the runs of its objective.

    Keys are given relative to ``objective.`` (``surrogate.angle_deg``); a run that lacks a
    differing key gets the value ``None``. All methods of one objective are pooled, so CMA-ES and
    SurGE on the same surrogate angle land on the same problem."""
    out = {run_id: {} for run_id in objectives}
    for ids in _members(objectives).values():
        if len(ids) < 2:
            continue
        differing = _differing(configs, ids, _is_problem_key)
        for rid in ids:
            cfg = configs.get(rid, {})
            out[rid] = {k[len(PROBLEM_PREFIX):]: cfg.get(k) for k in differing}
    return out


def problem_variant(problem_config: dict) -> str:
    """{"surrogate.angle_deg": 30} -> "surrogate.angle_deg=30" ("" for no keys)."""
    return ", ".join(f"{k}={'unset' if v is None else _text(v)}" for k, v in problem_config.items())


def split_configs(configs: dict[str, dict], objectives: dict[str, str],
                  methods: dict[str, str]) -> dict[str, dict]:
    """run_id -> {problem_config, problem_variant, problem, variant}: the problem/method-variant split.

    ``configs``: run_id -> flat config; ``objectives`` / ``methods``: run_id -> config names.
    Differing ``objective.*`` keys make the problem (pooled over methods); every other differing
    key (seed and ``hydra.*`` aside) makes a method variant inside (objective, method)."""
    problems = problem_configs(configs, objectives)
    variants = variant_labels(configs, {rid: (objectives[rid], methods[rid]) for rid in objectives})
    out = {}
    for rid in objectives:
        pv = problem_variant(problems[rid])
        out[rid] = dict(problem_config=problems[rid], problem_variant=pv,
                        problem=naming.problem_label(objectives[rid], pv), variant=variants[rid])
    return out


# ---------------------------------------------------------------- everything


RUN_COLUMNS = (
    "run_id", "path", "status", "error", "method", "variant", "label", "objective", "problem",
    "problem_variant", "problem_config", "seed",
    "generations_planned", "generations_done", "params", "units", "best_design", "summary_final_bsf",
    "git_commit", "issues", "f_opt",
)


def load(paths, statuses: tuple[str, ...] = (STATUS_COMPLETE,)) -> Records:
    """Read every record under ``paths``. ``statuses`` chooses which runs the statistics use."""
    run_dirs, land_dirs = find_record_dirs(paths)
    rows, gens, pops, configs, issues, record_issues = [], [], [], {}, [], []
    naming.clear_registered()  # displays, parameter units and labels, cost terms: from these records
    # progress on a terminal only (disable=None): loading a few hundred runs takes seconds
    for run_dir in tqdm(run_dirs, desc="analysis: loading runs", unit="run", disable=None, leave=False):
        notes: list[str] = []
        try:
            row, g, p, cfg = read_run(run_dir, notes)
        except CorruptRecord as exc:
            row, g, p, cfg = corrupt_row(run_dir, str(exc)), pd.DataFrame(), pd.DataFrame(), {}
            notes = [str(exc)]
        record_issues += [(str(run_dir), note) for note in notes]
        if row["status"] in ("interrupted", "over-long", "unreadable"):
            record_issues.append((str(run_dir), f"{row['status']}: {row['error']}"))
        kind = row.pop("kind")
        if kind == "landscape":  # a landscape job that has not written landscape.csv
            issues.append((str(run_dir), f"no {LANDSCAPE} (status {row['status']}; {row['error'] or 'no error'})"))
            continue
        if kind != "run":  # another tool's record (e.g. gradquality): not an optimisation run
            issues.append((str(run_dir), f"a '{kind}' record, not an optimisation run"))
            continue
        rows.append(row)
        configs[row["run_id"]] = cfg
        if not g.empty:
            gens.append((row["run_id"], g))
        if not p.empty:
            pops.append((row["run_id"], p))
    for row in sorted(rows, key=lambda r: r["path"]):
        register_display(row)
    naming.disambiguate(r["method"] for r in rows)
    split = split_configs(configs, {r["run_id"]: r["objective"] for r in rows},
                          {r["run_id"]: r["method"] for r in rows})
    for row in rows:
        row.update(split[row["run_id"]])
        row["label"] = naming.run_label(row["method"], row["variant"])
    runs = pd.DataFrame(rows, columns=list(RUN_COLUMNS))
    if not runs.empty:
        order = sorted(range(len(runs)), key=lambda i: (
            naming.problem_sort_key(runs["objective"][i], runs["problem_variant"][i]),
            naming.sort_key(runs["method"][i], runs["variant"][i]),
            runs["seed"][i] if runs["seed"][i] == runs["seed"][i] else math.inf, runs["path"][i]))
        runs = runs.iloc[order].reset_index(drop=True)
    landscapes = []
    for land_dir in land_dirs:
        try:
            landscapes.append(read_landscape(land_dir))
        except (ValueError, OSError, KeyError) as exc:
            print(f"analysis: skipping landscape {land_dir}: {exc}", file=sys.stderr)
            issues.append((str(land_dir), f"{type(exc).__name__}: {exc}"))
    return Records(
        runs=runs,
        generations=_concat(gens, ["run_id", "generation"]),
        population=_concat(pops, ["run_id", "generation"]),
        landscapes=landscapes,
        statuses=tuple(statuses),
        landscape_issues=issues,
        record_issues=record_issues + plan_issues(run_dirs),
    )


def register_display(row: dict) -> None:
    """Register the display metadata a run carries (summary.json, else .hydra/config.yaml) for its
    method; a malformed block is reported on stderr and the method falls back (naming.display)."""
    node = row.pop("display", None)
    if node is None:
        return
    try:
        found = naming.parse_display(row["method"], node)
    except ValueError as exc:
        print(f"analysis: {row['path']}: {exc}; using the fallback", file=sys.stderr)
        return
    if found is not None:
        naming.register(row["method"], found)


def _concat(frames: list[tuple[str, pd.DataFrame]], columns: list[str]) -> pd.DataFrame:
    """(run_id, frame) pairs as one frame: run_id first, then the frames' columns in the order they
    first appear (what concatenating the frames with a run_id column each would give)."""
    if not frames:
        return pd.DataFrame(columns=columns)
    frame = pd.concat([f for _, f in frames], ignore_index=True)
    frame = frame.drop(columns="run_id") if "run_id" in frame else frame  # a recorded run_id column is replaced
    ids = np.repeat(np.array([r for r, _ in frames], dtype=object), [len(f) for _, f in frames])
    frame.insert(0, "run_id", pd.Series(ids, index=frame.index).astype(str))
    return frame


# ---------------------------------------------------------------- robust scores (surge_bench.robustness)

ROBUST_COLUMNS = ("run_id", "robust_raw", "robust_mean", "robust_std", "robust_worst", "robust_k", "robust_sigma",
                  "robust_raw_matches_record")


def load_robustness(runs: pd.DataFrame, key: str) -> pd.DataFrame:
    """One row per run whose ``robustness.json`` has scores under ``key`` (the settings key of
    :func:`surge_bench.robustness.settings_key`, e.g. ``k=32,sigma=0.0001,seed=0``); an unreadable
    file counts as no scores."""
    rows = []
    for run_id, path in zip(runs["run_id"], runs["path"]):
        try:
            entry = read_scores(Path(path)).get(key)
        except (OSError, ValueError, AttributeError):
            continue
        if not isinstance(entry, dict):
            continue
        rows.append({"run_id": run_id, "robust_raw": entry.get("raw"), "robust_mean": entry.get("mean"),
                     "robust_std": entry.get("local_sensitivity", entry.get("std")), "robust_worst": entry.get("worst"), "robust_k": entry.get("k"),
                     "robust_sigma": entry.get("sigma"),
                     "robust_raw_matches_record": entry.get("raw_matches_record")})
    return pd.DataFrame(rows, columns=list(ROBUST_COLUMNS))


# ---------------------------------------------------------------- recommendation scores (surge_bench.recommendation)

RECOMMENDATION_FIELDS = ("f_nominal", "f_tolerance_mean", "f_tolerance_std", "f_heldout_mean")


def load_recommendations(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per run with a ``recommendation.json`` (``python -m surge_bench.robustness --tolerance``):
    run_id, tolerance, draws, n_heldout and, for design in (best, mean), ``<design>_<field>`` for the
    fields of :data:`RECOMMENDATION_FIELDS` (NaN where the run has no mean or no held-out starts); an
    unreadable file counts as none."""
    import json

    columns = ["run_id", "tolerance", "draws", "n_heldout",
               *[f"{d}_{f}" for d in ("best", "mean") for f in RECOMMENDATION_FIELDS]]
    rows = []
    for run_id, path in zip(runs["run_id"], runs["path"]):
        try:
            doc = json.loads((Path(path) / "recommendation.json").read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(doc, dict) or doc.get("kind") != "recommendation":
            continue
        row = {"run_id": run_id, "tolerance": doc.get("tolerance"), "draws": doc.get("draws"),
               "n_heldout": len(doc.get("heldout_starts") or [])}
        for design in ("best", "mean"):
            entry = doc.get(design) or {}
            for f in RECOMMENDATION_FIELDS:
                value = entry.get(f)
                row[f"{design}_{f}"] = np.nan if value is None else float(value)
        rows.append(row)
    return pd.DataFrame(rows, columns=columns)
