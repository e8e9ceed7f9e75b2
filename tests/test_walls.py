"""The walls between the packages hold: each import, in a fresh interpreter, pulls in none of the
packages above it (the harness no MUPS tool and no analysis, the diagnostics no harness, the
analysis' names no objective)."""
from __future__ import annotations

import subprocess
import sys

import pytest

CASES = [
    ("surge_bench.robustness", ("analysis", "mups_tools")),
    ("surge_bench.run", ("analysis", "mups_tools")),
    ("objectives.mups.diagnostics.survey", ("surge_bench", "mups_tools", "analysis")),
    ("analysis.naming", ("objectives",)),
    ("analysis.metrics", ("objectives",)),
]


@pytest.mark.parametrize(("module", "forbidden"), CASES)
def test_an_import_pulls_in_nothing_above_it(module, forbidden):
    code = (f"import sys, {module}; "
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {forbidden!r}))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]", f"{module} imports {res.stdout.strip()}"
