"""Analysis of surge-bench run records: load → metrics → one module per figure → report.

``python -m analysis [RUN_OR_SWEEP_DIRS ...] [--out DIR]`` finds run folders by their records
(docs/records.md), reads them into tidy pandas frames (:mod:`analysis.load`), computes the
paper's statistics (:mod:`analysis.metrics`) and writes the Table II layout (:mod:`analysis.table`)
and the figures (``fig_*`` modules, styled by :mod:`analysis.style`) into a report folder
(:mod:`analysis.report`).
"""
