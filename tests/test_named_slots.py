"""The design vector's column groups are named slices of ParameterSet, and the compiled callback's header
and scratch slots come from one ordered list each (objectives/mups/compiled.py ``layout``)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from objectives.mups import constants as C
from objectives.mups import leg
from objectives.mups.compiled import ENV, ENV_SCRATCH, HEADER_SIZE, SC, SCRATCH, H, layout
from objectives.mups.parameters import ParameterSet, parameter_set

ROOT = Path(__file__).resolve().parent.parent


def test_column_groups_are_named_slices():
    spring, legs = parameter_set("spring"), parameter_set("leg")
    assert spring.names[spring.spring] == C.PARAM_NAMES and spring.names[spring.morphology] == ()
    assert legs.names[legs.spring] == C.PARAM_NAMES and legs.names[legs.morphology] == leg.NAMES
    design = np.arange(8.0)[None]
    assert design[:, ParameterSet.morphology].tolist() == [[4.0, 5.0, 6.0, 7.0]]


def test_no_column_number_for_a_group_outside_parameters():
    pattern = re.compile(r"design\[[:., ]*(4:|4 \+|:4\])")
    hits = [f"{p.relative_to(ROOT)}:{i}" for base in ("objectives", "mups_tools", "surge_bench")
            for p in (ROOT / base).rglob("*.py") for i, line in enumerate(p.read_text().splitlines(), 1)
            if pattern.search(line)]
    assert hits == []


def test_layout_offsets_follow_the_list():
    L = layout("L", [("A", 2), ("B", 1), ("C", 3)])
    assert (L.A, L.B, L.C, L.SIZE) == (0, 2, 3, 6)
    assert [int(m) for m in H] == list(range(len(H))) and H.SIZE <= HEADER_SIZE
    assert (SC.ACTION, SC.TARGET, SC.MOTOR_SUM, SC.SPRING_SUM, SC.SIZE) == (0, 2, 4, 6, 7) and SC.SIZE <= SCRATCH
    assert (ENV.QPOS, ENV.QVEL, ENV.CTRL) == (0, 5, 10) and ENV.SIZE <= ENV_SCRATCH
