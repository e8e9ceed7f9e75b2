"""Analysis of surge-bench run records: load → metrics → one module per figure → report.

``python -m analysis [RUN_OR_SWEEP_DIRS ...] [--out DIR]`` finds run folders by their records
(docs/records.md), reads them into tidy pandas frames (:mod:`analysis.load`), computes the
paper's statistics (:mod:`analysis.metrics`) and writes the Table II layout (:mod:`analysis.table`)
and the figures (``fig_*`` modules, styled by :mod:`analysis.style`) into a report folder
(:mod:`analysis.report`).

Runs are faceted by *problem* (objective plus the ``objective.*`` config keys that differ, e.g.
``rosenbrock (surrogate.angle_deg=30)``) and labelled by *method variant* (optimizer plus the
other differing keys, e.g. ``SurGE (eta0=0.3)``); see :mod:`analysis.load`. Figures per problem:
:mod:`analysis.fig_bsf` (vs generation and vs evaluations), :mod:`analysis.fig_params`,
:mod:`analysis.fig_ecdf`, :mod:`analysis.fig_terms`, :mod:`analysis.fig_spring`; across problems:
:mod:`analysis.fig_bias` and, over a suite of problems, :mod:`analysis.suite` (COCO-style target
ladder, ERT, leaderboard, noise floor), :mod:`analysis.suite_table` and :mod:`analysis.fig_suite_ecdf`;
from landscape records: :mod:`analysis.fig_landscape`. The whole report on one self-contained
page: :mod:`analysis.html_report` (``index.html``).

``python -m analysis.query "SQL" [DIRS]`` (:mod:`analysis.query`) runs DuckDB SQL over the records
of every run in place (tables ``runs``, ``generations``, ``population``); ``python -m analysis
--where SQL`` selects runs with the same conditions. ``python -m analysis.export {coco,ioh} DIRS --out X``
(:mod:`analysis.export`; the runs in :mod:`analysis.export_runs`, written by :mod:`analysis.export_coco` and
:mod:`analysis.export_ioh`) in COCO's and
IOHprofiler's data formats, for cocopp, IOHanalyzer and iohinspector.
"""
