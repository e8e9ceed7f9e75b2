"""What the harness wrote into a folder, proven, never guessed from names: ``manifest.json``.

Every folder the harness writes into (a run's or a tool's ``hydra.run.dir``, a sweep's
``hydra.sweep.dir``, each job folder of a sweep) holds a ``manifest.json`` beside its records:
``{"id", "kind": run | sweep | job, "sweep": <the sweep's id, for a job>, "files": {path: [size,
inode] or null}, "folders": [...]}``. A path enters it only when the harness itself wrote it, at the
moment it did: :func:`surge_bench.claims.claim` (``claim.json``), the :class:`Recorder
<surge_bench.records.Recorder>` (records, every generation), :class:`surge_bench.run_dir.RunDirGuard`
(Hydra's ``.hydra/`` files and the job log at the job's start; whatever the job created in its
folder, tool outputs included, at its end; ``multirun.yaml`` and submitit's folder, declared while
their place is still empty), the robustness tool (``robustness.json``).

A listed file is the harness's while it is a regular file (not a link) with the recorded inode
and at least the recorded size (the harness appends to logs and CSVs after the last entry; a file
replaced or cut since is not proven). ``overwrite=true`` removes exactly those paths
(:func:`removable`), nothing matched by a pattern. A folder with no manifest (written by an older
surge-bench) is judged by :func:`old_format_owned`: exact file names at exact places, never a
pattern that spans folders.

Written by hand: no library records which process created which file.
"""
from __future__ import annotations

import json
import os
import re
import secrets
import stat
import tempfile
from pathlib import Path

NAME = "manifest.json"
CLAIM = "claim.json"

#: exact names an older surge-bench wrote at a run's (or a tool's) top level, and in a sweep's job folder
OLD_RUN_FILES = frozenset({
    CLAIM, "summary.json", "generations.csv", "population.csv", "robustness.json", "landscape.csv",
    "gradquality.csv", "report.json", "report.md", "rollout.gif", "timeseries.png", "bench.json", "survey.md",
    "progress.csv", "progress.png", "policy.pt", "policy_warm_start.pt",
    *(f"{job}.log" for job in ("surge_bench", "landscape", "gradquality", "render", "bench", "survey",
                               "train_policy", "policy_report", "robustness")),
})
OLD_HYDRA_FILES = frozenset({"config.yaml", "hydra.yaml", "overrides.yaml"})
_OLD_TMP = re.compile(r"\.summary\.json\.[A-Za-z0-9_]+\.tmp")
_OLD_BACKUP = re.compile(r"multirun\.\d{8}T\d{6}\.yaml")
_SUBMITIT_DIR = re.compile(r"[0-9_%a-z]+")
_SUBMITIT_FILE = re.compile(r"[0-9_%a-z]+_(submitted\.pkl|result\.pkl|log\.out|log\.err|submission\.sh)")


class LinkRefused(OSError):
    """A link met inside a run folder: surge-bench never follows one."""


def _lstat(path: Path):
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def load(folder: Path) -> dict | None:
    """folder's manifest as a dict (read without following a link); None when there is none or it is unusable."""
    try:
        fd = os.open(Path(folder) / NAME, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        with os.fdopen(fd, "rb") as fh:
            data = json.loads(fh.read())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("files"), dict) else None


def _save(folder: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{NAME}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(data, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, Path(folder) / NAME)  # replaces a link at the name, never writes through it
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _entry(folder: Path, rel: str) -> list[int] | None:
    st = _lstat(Path(folder) / rel)
    if st is None:
        return None
    if not stat.S_ISREG(st.st_mode):
        raise LinkRefused(f"{Path(folder) / rel} is a link or not a file; surge-bench never writes through a link")
    return [st.st_size, st.st_ino]


def note(folder: Path, *rels: str, kind: str | None = None, sweep: str | None = None,
         declare: tuple[str, ...] = (), folders: tuple[str, ...] = ()) -> dict:
    """Record that the harness has just written rels (paths relative to folder) with their size and
    inode; ``declare``: files about to be written by Hydra into a place checked empty (listed without
    size until the next note); ``folders``: folders created for the harness alone (submitit's).
    Creates the manifest (kind, sweep id) if there is none; returns it."""
    folder = Path(folder)
    data = load(folder) or {"id": secrets.token_hex(8), "kind": kind, "sweep": sweep, "files": {}, "folders": []}
    if kind and not data.get("kind"):
        data["kind"] = kind
    if sweep and not data.get("sweep"):
        data["sweep"] = sweep
    for rel in declare:
        data["files"][rel] = None
    for rel in rels:
        entry = _entry(folder, rel)
        if entry is not None:
            data["files"][rel] = entry
    data["folders"] = sorted({*data.get("folders", []), *folders})
    _save(folder, data)
    return data


def note_if_kept(folder: Path, *rels: str) -> None:
    """:func:`note` rels when folder already has a manifest (a folder the harness claimed or a job
    folder of a sweep); a folder without one (a plain :func:`surge_bench.run.run` call) is left so."""
    if (Path(folder) / NAME).is_file():
        note(folder, *rels)


def refresh(folder: Path) -> None:
    """Update the sizes of listed files that are still the same files (same inode; declared ones
    take the inode they now have); adds nothing else."""
    folder = Path(folder)
    data = load(folder)
    if data is None:
        return
    for rel, old in list(data["files"].items()):
        st = _lstat(folder / rel)
        if st is not None and stat.S_ISREG(st.st_mode) and (old is None or old[1] == st.st_ino):
            data["files"][rel] = [st.st_size, st.st_ino]
    _save(folder, data)


def proven(folder: Path, rel: str, entry) -> bool:
    """Whether folder/rel is still the file the harness listed (regular, same inode, not shorter)."""
    st = _lstat(Path(folder) / rel)
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    return entry is None or (st.st_ino == entry[1] and st.st_size >= entry[0])


def walk(folder: Path):
    """(relative path, is a folder, is a link) of everything under folder, links never followed, sorted."""
    folder = Path(folder)
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        here = Path(dirpath)
        for name in sorted(dirnames):
            path = here / name
            link = path.is_symlink()
            out.append((path.relative_to(folder).as_posix(), True, link))
            if link:
                dirnames.remove(name)  # os.walk does not descend into a link by default; said here too
        for name in filenames:
            path = here / name
            out.append((path.relative_to(folder).as_posix(), False, path.is_symlink()))
    return sorted(out)


_SUBMITIT_LINK = re.compile(r"\.submitit/\.submission_file_[0-9a-f]+\.sh")


def submitit_link(folder: Path, rel: str) -> bool:
    """Whether rel is the link submitit leaves beside its job folders (``.submitit/.submission_file_<uuid>.sh``,
    pointing at that job's ``<id>_submission.sh`` in the same ``.submitit/``): submitit's own, never opened here."""
    path = Path(folder) / rel
    if not (_SUBMITIT_LINK.fullmatch(rel) and path.is_symlink()):
        return False
    target = Path(os.path.normpath(path.parent / os.readlink(path)))
    return path.parent.absolute() in target.absolute().parents


def links(folder: Path) -> list[str]:
    """Links anywhere under folder (relative paths, sorted) but submitit's own: none may be followed."""
    return [rel for rel, _, link in walk(folder) if link and not submitit_link(folder, rel)]


def old_format_owned(rel: str, sweep: bool) -> bool:
    """Whether rel is a file an older surge-bench (no manifest) wrote at that very place: exact names
    at the top, in ``.hydra/``, in a sweep's job folder (and its ``.hydra/``), in submitit's folder."""
    parts = rel.split("/")
    if parts[0] == ".submitit":
        return sweep and len(parts) == 3 and bool(_SUBMITIT_DIR.fullmatch(parts[1])
                                                   and _SUBMITIT_FILE.fullmatch(parts[2]))
    if sweep and len(parts) >= 2 and parts[0] != ".hydra":
        parts = parts[1:]  # a job folder of the sweep
    if len(parts) == 2:
        return parts[0] == ".hydra" and parts[1] in OLD_HYDRA_FILES
    if len(parts) != 1:
        return False
    name = parts[0]
    return (name in OLD_RUN_FILES or bool(_OLD_TMP.fullmatch(name))
            or (sweep and (name == "multirun.yaml" or bool(_OLD_BACKUP.fullmatch(name)))))


def adopt_old_format(folder: Path, kind: str) -> dict:
    """Give a folder an older surge-bench wrote (no manifest) one, listing only its exact known files."""
    folder = Path(folder)
    top_only = kind == "sweep"
    rels = [rel for rel, is_dir, link in walk(folder) if not is_dir and not link
            and old_format_owned(rel, sweep=False if not top_only else True)
            and (not top_only or "/" not in rel or rel.startswith(".submitit/"))]
    return note(folder, *rels, kind=kind)


def _in_old_job(folder: Path, rel: str) -> bool:
    """Whether rel lies at the top, in .hydra/ or .submitit/, or in a child folder that Hydra marked as
    a job of a sweep (its ``.hydra/overrides.yaml``): a user's ``notes/summary.json`` is not a job's."""
    parts = rel.split("/")
    if len(parts) == 1 or parts[0] in (".hydra", ".submitit"):
        return True
    marker = Path(folder) / parts[0] / ".hydra" / "overrides.yaml"
    return marker.is_file() and not marker.is_symlink() and not (Path(folder) / parts[0]).is_symlink()


def _job_of(folder: Path, child: str, sweep_id: str | None) -> dict | None:
    """The manifest of child when it is a job folder of the sweep whose id is sweep_id."""
    data = load(Path(folder) / child)
    if data and data.get("kind") == "job" and sweep_id is not None and data.get("sweep") == sweep_id:
        return data
    return None


def removable(folder: Path) -> tuple[list[str], list[str]]:
    """(the harness's files under folder, everything else) as relative paths, sorted; links and
    folders that hold no harness file are "else". Only a folder with claim.json is ever asked."""
    folder = Path(folder)
    top = load(folder)
    entries = walk(folder)
    owned: set[str] = set()
    owned_dirs: set[str] = set()
    if top is None:  # written by an older surge-bench
        sweep = (folder / "multirun.yaml").is_file()
        owned = {rel for rel, is_dir, link in entries if not is_dir and not link and old_format_owned(rel, sweep)
                 and _in_old_job(folder, rel)}
    else:
        owned.add(NAME)
        owned |= {rel for rel, entry in top["files"].items() if proven(folder, rel, entry)}
        owned_dirs |= {d for d in top.get("folders", []) if not (folder / d).is_symlink()}
        if top.get("kind") == "sweep":
            for rel, is_dir, link in entries:
                if not is_dir or link or "/" in rel or rel in owned_dirs:
                    continue
                job = _job_of(folder, rel, top.get("id"))
                if job is not None:
                    owned.add(f"{rel}/{NAME}")
                    owned |= {f"{rel}/{r}" for r, e in job["files"].items() if proven(folder / rel, r, e)}
                elif load(folder / rel) is None and not (folder / rel / CLAIM).exists():
                    owned |= {r for r, d, lk in entries if r.startswith(rel + "/") and not d and not lk
                              and old_format_owned(r, sweep=True) and _in_old_job(folder, r)}  # before manifests
    mine, other = [], []
    for rel, is_dir, link in entries:
        in_owned_dir = any(rel == d or rel.startswith(d + "/") for d in owned_dirs)
        if link and submitit_link(folder, rel) and (in_owned_dir or top is None):
            mine.append(rel)  # removed as a link, its target never touched
        elif link:
            other.append(rel)
        elif is_dir:
            if not (in_owned_dir or any(o.startswith(rel + "/") for o in owned)):
                other.append(rel)
        elif rel in owned or in_owned_dir:
            mine.append(rel)
        else:
            other.append(rel)
    other = [o for o in other if not any(x.startswith(o + "/") for x in other)]  # a folder by what is in it
    return mine, other


def remove(folder: Path, files: list[str]) -> None:
    """Delete exactly these files under folder (never through a link), then the folders they leave empty."""
    folder = Path(folder)
    parents = set()
    for rel in files:
        path = folder / rel
        path.unlink(missing_ok=True)  # a link (submitit's) goes as a link: unlink never follows it
        parent = Path(rel).parent
        while str(parent) not in ("", "."):
            parents.add(parent)
            parent = parent.parent
    for rel in sorted(parents, key=lambda p: len(p.parts), reverse=True):
        path = folder / rel
        if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
            path.rmdir()
