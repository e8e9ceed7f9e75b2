"""Run records: generations.csv, population.csv and summary.json (names in docs/records.md).

Rows are appended and flushed every generation and summary.json is rewritten atomically (a
temp file unique to the writer, then a rename), so a run that dies leaves everything it had,
with status ``running`` (plus a heartbeat that tells readers the writer is gone, see
:mod:`surge_bench.records.heartbeat`), ``failed`` or ``interrupted``, never ``complete``. Timing
columns are the trailing ``time_*`` columns of generations.csv, so records of the same config
and seed compare byte for byte once :func:`strip_timing` cuts them off.

A filesystem fault (disk full, a folder gone read-only) never leaves a torn row: a generation's
rows go into both CSVs in one ``write`` each, and when either fails both files are cut back to
where the generation began (:meth:`Recorder.write`). The final status is then recorded if the
disk takes it — as a new file, or failing that rewritten in the blocks summary.json already
holds (:func:`write_json_in_place`); if neither can be written, the last whole row is the end.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from objectives.space import DesignSpace
from optimizers.base import EXTRA_NAMES, RECORD_EXTRAS, Generation
from surge_bench import manifest
from surge_bench.records.heartbeat import heartbeat

EXTRA_COLUMNS = EXTRA_NAMES  # the optimizer record-extras schema lives in optimizers/base.py
TIME_COLUMNS = ("time_s", "time_grad_s", "time_eval_s", "time_update_s")


def now_iso() -> str:
    """The current UTC time in ISO 8601, to the second."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def fmt(value) -> str:
    """Exact, platform-independent text for a number (repr round-trips floats)."""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, str):
        return value
    return repr(float(value))


def _json_safe(obj):
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(path: Path, obj: dict, note: bool = True) -> None:
    """Write obj as JSON atomically: a reader never sees half a file; NaN -> null.

    The temp file is unique per writer (tempfile in the same folder), so concurrent writers never
    share or delete each other's temp file; the rename is atomic on POSIX and replaces a link at
    the name instead of writing through it. With ``note`` the file goes into its folder's manifest
    (when the folder has one: :mod:`surge_bench.manifest`)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes it private; records are meant to be read
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(_json_safe(obj), indent=2) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    if note:
        manifest.note_if_kept(path.parent, path.name)


def write_json_in_place(path: Path, obj: dict) -> None:
    """Rewrite an existing JSON file over its own bytes, then cut it to length: needs no new space when
    the text is not longer than the blocks the file already holds (the fallback of a full disk)."""
    data = (json.dumps(_json_safe(obj), indent=2) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_NOFOLLOW)
    try:
        os.pwrite(fd, data, 0)
        os.ftruncate(fd, len(data))
    finally:
        os.close(fd)


def flat_config(cfg) -> dict:
    """The run's resolved config flattened to dotted keys (``optimizer.eta0``) for summary.json.

    This is what makes records queryable (:mod:`analysis.query`, the MLflow callback): every swept
    setting is a column. Lists stay lists; ``hydra`` keys are not part of a job's config."""
    from omegaconf import DictConfig, OmegaConf

    container = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    out: dict = {}

    def walk(node, prefix: str) -> None:
        for key, value in node.items():
            if isinstance(value, dict) and value:
                walk(value, f"{prefix}{key}.")
            else:
                out[f"{prefix}{key}"] = value

    walk({k: v for k, v in container.items() if k != "hydra"}, "")
    return out


def strip_timing(path: Path) -> bytes:
    """generations.csv without its trailing time_* columns (for byte comparisons)."""
    lines = Path(path).read_text().splitlines()
    header = lines[0].split(",")
    cut = header.index(TIME_COLUMNS[0])
    return "\n".join(",".join(line.split(",")[:cut]) for line in lines).encode()


class Recorder:
    def __init__(self, run_dir: Path, space: DesignSpace, meta: dict):
        self.dir = Path(run_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.space = space
        self.generations_path = self.dir / "generations.csv"
        self.population_path = self.dir / "population.csv"
        self.summary_path = self.dir / "summary.json"
        self.evaluations = 0
        self.bsf = math.inf
        self.bsf_x = space.x0.copy()
        self.gen_times: list[float] = []
        self._gen_header: list[str] | None = None
        self._pop_header: list[str] | None = None
        self._last_pop_mean = math.nan
        self.summary = {"status": "running", "error": None, **meta, "generations_done": 0,
                        "params": list(space.names), "units": list(space.units), "final_bsf": None,
                        "best_design": None, "best_x": None, "final_population_gap": None,
                        "median_time_per_generation_s": None, "evaluations": 0, "start_time": now_iso(),
                        "end_time": None}
        self._write_summary()

    # -- rows ---------------------------------------------------------------------------------
    def write(self, generation: int, gen: Generation) -> dict:
        """Append one generation; returns the generation row (for logging)."""
        ev, X = gen.evaluation, gen.candidates
        self.evaluations += gen.evaluations
        best = int(np.argmin(ev.fitness))
        if ev.fitness[best] < self.bsf:
            self.bsf, self.bsf_x = float(ev.fitness[best]), X[best].copy()
        self._last_pop_mean = float(np.mean(ev.fitness))
        time_s = float(sum(gen.timings.values()))
        self.gen_times.append(time_s)
        row = {"generation": generation, "evaluations": self.evaluations, "gen_best": float(ev.fitness[best]),
               "bsf": self.bsf, "pop_mean_fitness": self._last_pop_mean, "pop_std_fitness": float(np.std(ev.fitness)),
               "n_flagged": int(np.sum(ev.flagged)), "sigma": gen.sigma}
        row.update({c.name: gen.extras.get(c.name, c.default) for c in RECORD_EXTRAS})
        mean_phys, bsf_phys = self.space.to_physical(gen.mean), self.space.to_physical(self.bsf_x)
        row.update({f"mean_{p}": v for p, v in zip(self.space.names, mean_phys)})
        row.update({f"bsf_{p}": v for p, v in zip(self.space.names, bsf_phys)})
        row.update({f"x_mean_{p}": v for p, v in zip(self.space.names, gen.mean)})
        row.update({k: v for k, v in sorted(gen.extras.items()) if k not in EXTRA_COLUMNS})
        row.update({"time_s": time_s, "time_grad_s": gen.timings.get("grad_s", math.nan),
                    "time_eval_s": gen.timings.get("eval_s", math.nan),
                    "time_update_s": gen.timings.get("update_s", math.nan)})
        sizes = [self._size(self.generations_path), self._size(self.population_path)]
        try:
            gen_header = self._append(self.generations_path, self._gen_header, [row])
            pop_header = self._append(self.population_path, self._pop_header, self._population_rows(generation, gen))
        except OSError:  # disk full, read-only: cut both back to the last whole generation
            for path, size in zip((self.generations_path, self.population_path), sizes):
                self._truncate(path, size)
            raise
        self._gen_header, self._pop_header = gen_header, pop_header
        self._update_summary(generation)
        return row

    @staticmethod
    def _size(path: Path) -> int | None:
        try:
            return path.stat().st_size
        except FileNotFoundError:
            return None

    @staticmethod
    def _truncate(path: Path, size: int | None) -> None:
        try:
            if size is None:
                path.unlink(missing_ok=True)
            else:
                os.truncate(path, size)
        except OSError:
            pass  # nothing more can be done; readers drop a torn last row (analysis.load)

    def _population_rows(self, generation: int, gen: Generation) -> list[dict]:
        ev, X = gen.evaluation, gen.candidates
        phys = self.space.to_physical(X)
        rows = []
        for i in range(X.shape[0]):
            row = {"generation": generation, "index": i}
            row.update({p: phys[i, j] for j, p in enumerate(self.space.names)})
            row.update({f"x_{p}": X[i, j] for j, p in enumerate(self.space.names)})
            row.update({"fitness": ev.fitness[i], "flagged": bool(ev.flagged[i])})
            row.update({f"term_{t}": v[i] for t, v in ev.terms.items()})
            row["reason"] = (ev.reasons[i] or "").replace(",", ";").replace("\n", " ")
            rows.append(row)
        return rows

    @staticmethod
    def _append(path: Path, header: list[str] | None, rows: list[dict]) -> list[str]:
        """Append rows (and the header first when new) in one unbuffered write; returns the header."""
        new = header is None
        if new:
            header = list(rows[0].keys())
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        if new:
            writer.writerow(header)
        for row in rows:
            writer.writerow([fmt(row.get(col, math.nan)) for col in header])
        data = text.getvalue().encode()
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | (os.O_TRUNC if new else os.O_APPEND), 0o644)
        try:
            view = memoryview(data)
            while view:  # os.write may write less than asked
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        return header

    # -- summary ------------------------------------------------------------------------------
    def _update_summary(self, generation: int) -> None:
        self.summary.update({
            "generations_done": generation + 1,
            "final_bsf": self.bsf,
            "best_design": dict(zip(self.space.names, self.space.to_physical(self.bsf_x).tolist())),
            "best_x": self.bsf_x.tolist(),
            "final_population_gap": self._last_pop_mean - self.bsf,
            "median_time_per_generation_s": float(np.median(self.gen_times)),
            "evaluations": self.evaluations,
        })
        self._write_summary()

    def finish(self, status: str, error: str | None = None, **extra) -> None:
        """Record the final status. When the run ends on a filesystem fault, the status is written
        if the disk allows it at all (in place as a last resort) and never raises over that fault."""
        self.summary.update({"status": status, "error": error, "end_time": now_iso(), **extra})
        if status == "complete":
            self._write_summary()
            return
        try:
            self._write_summary()
        except OSError:
            try:
                write_json_in_place(self.summary_path, self.summary)
            except OSError:
                pass  # the records end at the last whole row; the summary says running, readers see interrupted

    def _write_summary(self) -> None:
        self.summary["heartbeat"] = heartbeat()
        write_json(self.summary_path, self.summary, note=False)
        manifest.note_if_kept(self.dir, *(p.name for p in (self.summary_path, self.generations_path,
                                                           self.population_path) if p.exists()))
