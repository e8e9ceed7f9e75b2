"""A damaged numba cache is recompiled, not a crash.

The ``cache=True`` kernels (``trajectory``, ``surrogate_adjoint`` and the formula files of ``formulas/``) load their
machine code from numba's cache folder (``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the source).
numba does not survive a damaged entry there (an index or data file cut short, emptied or
overwritten: ``UnpicklingError``, ``EOFError``, ... on the first call). :func:`drop_damaged`, called
at the end of each of those modules, loads each of the module's own cache entries the way numba
will (``IndexDataCacheFile._load_index`` / ``_load_data``); an entry that does not load is deleted,
so numba compiles it once more and writes it anew, and one line says so. Where it cannot be deleted
(a read-only cache folder), that function's on-disk cache is switched off for this process (compiled
in memory) and the line names ``NUMBA_CACHE_DIR`` and the fix. Only the entries of these modules'
own functions are ever touched. The code numba compiles is the same either way: records are identical.

Written by hand: numba has no option to skip a damaged cache entry (numba's ``caching`` module is
read through its own index/data-file class, so the check is exactly numba's load).
"""
from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

log = logging.getLogger("objectives.mups")
_SAID: list[str] = []  # modules whose damaged entries were reported on the console


def dispatcher_folder(module) -> str:
    """The cache folder numba uses for the module's kernels."""
    return next((d._cache._cache_path for d in _cached_dispatchers(module)), "?")


def _cached_dispatchers(module):
    """The module's own numba dispatchers with an on-disk cache."""
    from numba.core.caching import FunctionCache

    for value in vars(module).values():
        cache = getattr(value, "_cache", None)
        if isinstance(cache, FunctionCache) and getattr(value, "py_func", None) is not None \
                and value.py_func.__module__ == module.__name__:
            yield value


def _entry_files(cache_file) -> list[Path]:
    """The index and data files of one cache entry (``<function>-<line>.py311.nbi`` and its ``.N.nbc``)."""
    index = Path(cache_file._index_path)
    base = cache_file._index_name[: -len(".nbi")]
    return [index, *sorted(index.parent.glob(f"{base}.*.nbc"))] if index.parent.is_dir() else [index]


def _damage(cache_file) -> str | None:
    """Why numba could not load this entry (None when it loads, or there is none)."""
    try:
        overloads = cache_file._load_index()
        for name in overloads.values():
            cache_file._load_data(name)
    except FileNotFoundError:
        return None  # a missing file is numba's usual cache miss (or another process is rewriting it)
    except Exception as exc:  # noqa: BLE001 - UnpicklingError, EOFError, ValueError, ...: what numba would raise
        return f"{type(exc).__name__}: {exc}"
    return None


def drop_damaged(module_name: str) -> list[str]:
    """Check the cache entries of the module's cached functions; drop the damaged ones (module doc).
    Returns the names of the functions whose entry was damaged."""
    from numba.core.caching import NullCache

    module = sys.modules[module_name]
    damaged, stuck = [], []
    for dispatcher in _cached_dispatchers(module):
        cache_file = dispatcher._cache._cache_file
        why = _damage(cache_file)
        if why is None:
            continue
        damaged.append((dispatcher.py_func.__name__, why))
        try:
            for path in _entry_files(cache_file):
                if not path.is_symlink():
                    path.unlink(missing_ok=True)
        except OSError as exc:
            stuck.append(f"{path}: {exc.strerror or exc}")
            dispatcher._cache = NullCache()  # compiled in memory for this process; the folder is left as it is
    if stuck:
        log.warning("numba cache: damaged entries of %s cannot be removed (%s); compiled in memory instead: "
                    "delete them, or set NUMBA_CACHE_DIR to a writable folder (now %s)", module_name,
                    "; ".join(stuck), os.environ.get("NUMBA_CACHE_DIR") or "unset: __pycache__ beside the source")
    elif damaged:
        _SAID.append(module_name)  # one console line per process; the other modules' go to the log file
        log.log(logging.WARNING if len(_SAID) == 1 else logging.DEBUG,
                "numba cache: damaged entries dropped in %s (%s: %s; first: %s); recompiling once",
                dispatcher_folder(module), module_name, ", ".join(n for n, _ in damaged), damaged[0][1])
    return [n for n, _ in damaged]
