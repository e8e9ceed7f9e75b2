"""Can a path be written? One check for ``python -m analysis --out`` and ``analysis.query --csv``.

Checked before any work on the nearest folder that exists, so a bad target is one line (exit 2)
and leaves nothing behind; ``os.access`` is used because it also reports a read-only filesystem
to root, which permission bits do not.
"""
from __future__ import annotations

import os
from pathlib import Path


def write_problem(path: Path, folder: bool) -> str | None:
    """Why ``path`` (a ``folder`` to create files in, or a file to create) cannot be written, or None."""
    path = Path(path)
    if not folder and path.is_dir():
        return f"{path} is a folder; give a file name"
    above = path if folder else path.parent
    while not above.exists() and above != above.parent:
        above = above.parent
    if not above.is_dir():
        return f"{above} is a file, not a folder"
    target = path if path.exists() else above
    if os.access(target, os.W_OK | (os.X_OK if target.is_dir() else 0)):
        return None
    if os.statvfs(target).f_flag & os.ST_RDONLY:
        return f"{target} is on a read-only filesystem"
    return f"{target} is not writable (permission denied)"
