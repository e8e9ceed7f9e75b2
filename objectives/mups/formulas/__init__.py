"""One module per formula of MUPS v2, its forms side by side.

Each module holds one formula in up to three forms: the array form (numpy and torch through
:mod:`objectives.mups.arraymath`: the simulator's Python loop, the cost, the torch surrogate pass), the
scalar compiled forward (numba: the control loop in MuJoCo's C threads, :mod:`objectives.mups.compiled`)
and the compiled adjoint (numba: the surrogate pass of :mod:`objectives.mups.surrogate_adjoint`). Its
docstring says which forms are written and which generated, and ``tests/test_formulas.py`` checks each
form on its own against the array form.

numba's disk cache keys a cached function by the hash of its own source file only, so a cached kernel
in one file that calls a formula of another would keep a stale compilation after the formula changed.
:func:`watch` marks a file whose cached kernels call formulas: their cache key then also holds the hash
of every formula file (:class:`FormulaCacheLocator`), so a change to any formula recompiles them. A file
calls ``watch(__file__)`` before its first ``@njit(cache=True)``.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba.core.caching import CacheImpl, _CacheLocator

_HERE = Path(__file__).resolve().parent
_WATCHED: set[str] = set()


def watch(py_file: str) -> None:
    """Key the numba disk cache of ``py_file``'s cached kernels also by the formula files' contents."""
    _WATCHED.add(os.path.realpath(py_file))


def formulas_stamp() -> str:
    """sha256 of every formula file's contents (sorted by name): the part of the key the formulas add."""
    h = hashlib.sha256()
    for path in sorted(_HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


class FormulaCacheLocator(_CacheLocator):
    """The locator numba would use for a watched file (any of its own, NUMBA_CACHE_DIR included), with the
    formulas' hash added to its source stamp; None for every other file (numba's own locators then)."""

    def __init__(self, inner):
        self._inner = inner

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_source_stamp(self):
        return (self._inner.get_source_stamp(), formulas_stamp())

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.realpath(py_file) not in _WATCHED:
            return None
        for other in CacheImpl._locator_classes:
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None


if FormulaCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, FormulaCacheLocator)
