"""Reading the run-record format (names in docs/records.md): which folders are records, and each
file of one. Never raises for a damaged record but :class:`CorruptRecord`, naming the file and why.

A folder is a record folder because of the files it holds, never because of its name:
``landscape.csv`` makes a landscape record; ``summary.json`` or ``generations.csv`` makes an
optimisation run; a bare ``.hydra/config.yaml`` is a job that wrote nothing yet. The robust scores
of a run live beside its records in ``robustness.json``, one entry per :func:`settings_key`.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

SUMMARY, GENERATIONS, POPULATION, LANDSCAPE = "summary.json", "generations.csv", "population.csv", "landscape.csv"
HYDRA_CONFIG = Path(".hydra") / "config.yaml"
ROBUSTNESS = "robustness.json"
TEXT_COLUMNS = ("reason",)  # the only non-numeric record column


class CorruptRecord(ValueError):
    """A record file that cannot be used; the message names the file and the reason."""


def find_record_dirs(paths) -> tuple[list[Path], list[Path]]:
    """(run folders, landscape folders) under the given paths, sorted, without duplicates."""
    runs, lands, seen = [], [], set()
    for root in paths:
        root = Path(root)
        if not root.is_dir():
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d != ".hydra")
            here = Path(dirpath)
            key = here.resolve()
            if key in seen:
                continue
            files = set(filenames)
            has_hydra = (here / HYDRA_CONFIG).is_file()
            if LANDSCAPE in files:
                seen.add(key)
                lands.append(here)
            elif SUMMARY in files or GENERATIONS in files or has_hydra:
                seen.add(key)
                runs.append(here)
    return sorted(runs), sorted(lands)


def read_config(run_dir: Path) -> dict:
    """.hydra/config.yaml as a plain dict (interpolations resolved where possible)."""
    path = Path(run_dir) / HYDRA_CONFIG
    if not path.is_file():
        return {}
    try:
        cfg = OmegaConf.load(path)
    except Exception as exc:  # noqa: BLE001 - yaml / omegaconf errors of a damaged file
        raise CorruptRecord(f"{HYDRA_CONFIG}: invalid YAML ({type(exc).__name__}: {str(exc).splitlines()[0]})") from None
    if not isinstance(cfg, DictConfig):
        raise CorruptRecord(f"{HYDRA_CONFIG}: expected a mapping, got a {type(cfg).__name__}")
    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except Exception:  # e.g. ${hydra:...} outside a Hydra app: compare the unresolved text
        return OmegaConf.to_container(cfg, resolve=False)


def read_summary(run_dir: Path) -> tuple[dict, str | None]:
    """(summary dict, problem text or None)."""
    path = Path(run_dir) / SUMMARY
    if path.is_symlink():
        return {}, f"{SUMMARY} is a link (never followed)"
    if not path.is_file():
        return {}, f"no {SUMMARY}"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return {}, f"{SUMMARY} unreadable: {type(exc).__name__}: {exc}"
    if not isinstance(data, dict):
        raise CorruptRecord(f"{SUMMARY}: expected a JSON object, got {type(data).__name__} {str(data)[:40]}")
    return data, None


def read_csv(path: Path, notes: list[str] | None = None, key: str | None = None) -> pd.DataFrame:
    """A record CSV: rows with the header's field count, every column numeric but ``reason``.

    A last line without its newline or with too few / too many fields (a run killed mid-write) is
    dropped and noted in ``notes``; a bad row elsewhere, a non-numeric cell, a header cut before its
    newline, a header without the ``key`` column (``generation`` for run records) or with empty or
    repeated names, or bytes the csv module cannot parse raise CorruptRecord. A header with no rows
    is a run that wrote no generation yet: an empty frame with the header's (numeric) columns."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return pd.DataFrame()
    text = path.read_text(errors="replace")
    lines = text.split("\n")
    torn = not text.endswith("\n")
    if torn and len(lines) == 1:
        raise CorruptRecord(f"{path.name}: header cut (no newline after it, no rows)")
    lines = [line for line in lines if line != ""] if not torn else lines
    if torn and len(lines) > 1:
        lines = lines[:-1]
        if notes is not None:
            notes.append(f"{path.name}: torn last row dropped (no newline)")
    try:
        header = next(csv.reader([lines[0]])) if lines else []
        rows = list(csv.reader(lines[1:]))
    except csv.Error as exc:
        raise CorruptRecord(f"{path.name}: not a CSV ({exc})") from None
    _check_header(path.name, header, key)
    bad = [i for i, row in enumerate(rows) if len(row) != len(header)]
    if bad and bad[-1] == len(rows) - 1:
        rows.pop()
        bad.pop()
        if notes is not None:
            notes.append(f"{path.name}: partial last row dropped (wrong field count)")
    if bad:
        raise CorruptRecord(f"{path.name}: row {bad[0] + 2} has a wrong number of fields "
                            f"({len(rows[bad[0]])}, header has {len(header)})")
    if not header:
        return pd.DataFrame()
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *rows])
    buf.seek(0)
    try:
        frame = pd.read_csv(buf)
    except (ValueError, pd.errors.ParserError) as exc:
        raise CorruptRecord(f"{path.name}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0]})") from None
    for col in frame.columns:
        if col in TEXT_COLUMNS or pd.api.types.is_numeric_dtype(frame[col]):
            continue
        values = pd.to_numeric(frame[col], errors="coerce")
        bad_cells = np.flatnonzero(values.isna() & frame[col].notna())
        if bad_cells.size:
            i = int(bad_cells[0])
            raise CorruptRecord(f"{path.name}: non-numeric value {frame[col].iloc[i]!r} in column {col!r} (row {i + 2})")
        frame[col] = values.astype(float)  # a header-only file: no rows, numeric columns
    return frame


def _check_header(name: str, header: list[str], key: str | None) -> None:
    """CorruptRecord unless the header names distinct, non-empty columns (``key`` among them)."""
    if not header:
        return
    if any(not col.strip() for col in header) or len(set(header)) != len(header):
        raise CorruptRecord(f"{name}: damaged header (empty or repeated column names)")
    if key is not None and key not in header:
        raise CorruptRecord(f"{name}: no {key!r} column in the header (garbage or not a surge-bench record)")


# Records written before the policy became the objective/policy group (issue 22) spell it as flat keys
# of the objective (policy: NAME, policy_params, policy_checkpoint); the factories those names meant.
LEGACY_POLICIES = {"reference": "objectives.mups.policy_api.ReferencePolicy.from_task",
                   "learned": "objectives.mups.learned.policy.LearnedPolicy.from_task"}


def upgrade_objective(node: dict) -> dict:
    """A recorded objective config in today's spelling, to build it again (the robust scores): the
    flat policy keys of older records become the objective/policy group's node. Other configs, and
    a policy name this table does not know (left for the objective's own error), are unchanged."""
    if not isinstance(node.get("policy"), str) or node["policy"] not in LEGACY_POLICIES:
        return node
    node = dict(node)
    name, params, checkpoint = node.pop("policy"), node.pop("policy_params", None), node.pop("policy_checkpoint", None)
    policy = {"_target_": LEGACY_POLICIES[name], "_partial_": True, **(params or {})}
    if checkpoint is not None:
        policy["checkpoint"] = checkpoint
    return {**node, "policy": policy}


def summary_or_none(run_dir: Path) -> dict | None:
    """A folder's summary.json as a dict; None when it is missing, unreadable or not an object."""
    try:
        summary, problem = read_summary(run_dir)
    except CorruptRecord:
        return None
    return None if problem else summary


# ---------------------------------------------------------------- the robust scores beside a run


def settings_key(k: int, sigma: float, seed: int) -> str:
    """The key of one setting in robustness.json, e.g. ``k=32,sigma=0.0001,seed=0``."""
    return f"k={int(k)},sigma={float(sigma)!r},seed={int(seed)}"


def read_scores(run_dir: Path) -> dict:
    """robustness.json of a run as {settings key: entry} ({} when there is none)."""
    path = Path(run_dir) / ROBUSTNESS
    if not path.is_file():
        return {}
    return dict(json.loads(path.read_text()).get("scores", {}))
