"""Suite tables and files (definitions in :mod:`analysis.suite`): suite_table.md (target ladder,
leaderboard, per-cell ranks and differences beside the noise floor, ERT), the same tables as an
index.html section, and the tidy frames suite_targets.csv (one row per run and target),
suite_ert.csv, suite_ranks.csv, suite_leaderboard.csv, suite_ecdf.csv (the curves; ``scope``
"suite" or the problem). Each table is built once as (caption, head, rows) and rendered to both."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import metrics, table
from analysis.suite import LADDER, Suite, ecdf

DASH = "—"


def _noise(value) -> str:
    return "n/a" if not np.isfinite(value) else table.fmt_num(value)


def _ratio(delta, noise) -> str:
    return DASH if not (np.isfinite(noise) and noise > 0 and np.isfinite(delta)) else f"{delta / noise:.2g}"


def _ert(value, succ, n) -> str:
    text = "∞" if not np.isfinite(value) else f"{value:.4g}"
    return f"{text} ({succ}/{n})"


def tables(suite: Suite) -> list[tuple[str, list[str], list[list[str]]]]:
    """(caption, head, rows) of every suite table, in the order of suite_table.md."""
    out = []
    problems = sorted(suite.ladder["problem"].unique()) if len(suite.ladder) else []
    levels = sorted(suite.ladder["level"].unique(), reverse=True)
    rows = []
    for problem in problems:
        part = suite.ladder[suite.ladder["problem"] == problem].sort_values("level", ascending=False)
        rows.append([problem, table.fmt_num(part["f_x0"].iloc[0]), part["f_x0_source"].iloc[0],
                     table.fmt_num(part["f_best"].iloc[0]), _noise(suite.noise.get(problem, np.nan)),
                     *[table.fmt_num(t) for t in part["target"]]])
    out.append(("Target ladder: f_best + l·(f(x0) − f_best) per problem, and its noise floor",
                ["problem", "f(x0)", "f(x0) from", "f_best", "noise floor", *[f"l = {lv:g}" for lv in levels]], rows))
    board = suite.leaderboard
    out.append((f"Leaderboard: mean rank of the mean final BSF over the cells (problem × budget), cells won at "
                f"BH-adjusted p < {metrics.ALPHA}",
                ["entrant", "mean rank", "cells", "won", "cells won"],
                [[e, f"{r:.2f}", str(c), str(w), wc or DASH] for e, r, c, w, wc in
                 zip(board["entrant"], board["mean_rank"], board["cells"], board["won"], board["won_cells"])]))
    for cell, part in suite.ranks.groupby("cell", sort=True):
        noise = suite.noise.get(part["problem"].iloc[0], np.nan)
        rows = [[e, str(n), table.fmt_bsf(m, s), f"{r:g}", table.fmt_num(d), _noise(noise), _ratio(d, noise),
                 DASH if b else table.fmt_p(p), table.fmt_p(q)]
                for e, n, m, s, r, d, b, p, q in zip(part["entrant"], part["n"], part["mean"], part["std"], part["rank"],
                                                      part["delta"], part["best"], part["p_bh_vs_best"],
                                                      part["p_bh_vs_floor"])]
        out.append((f"{cell}: final BSF, rank and the difference to the best beside the noise floor",
                    ["entrant", "runs", "final BSF", "rank", "Δ to best", "noise floor", "Δ / noise",
                     "p (BH) vs best", "p (BH) vs random search"], rows))
    order = {e: i for i, (e, *_) in enumerate(suite.entrants)}
    for cell, part in suite.ert.groupby("cell", sort=True):
        rows = []
        for entrant, e_part in sorted(part.groupby("entrant", sort=False), key=lambda t: order.get(t[0], 0)):
            e_part = e_part.sort_values("level", ascending=False)
            rows.append([entrant, *[_ert(v, s, n) for v, s, n in zip(e_part["ert"], e_part["successes"], e_part["runs"])]])
        out.append((f"{cell}: ERT in evaluations (runs that reached the target / runs)",
                    ["entrant", *[f"l = {lv:g}" for lv in levels]], rows))
    return out


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def to_markdown(suite: Suite) -> str:
    """suite_table.md: the definitions, then every table of :func:`tables`."""
    md = ["# Suite-level comparison", "",
          f"Cells: problem × budget (generations); entrants: methods (variants without the budget). "
          f"Targets per problem: f_best + l·(f(x0) − f_best), l ∈ {{{', '.join(f'{lv:g}' for lv in LADDER)}}}, "
          "f_best the best final BSF of any run on the problem, f(x0) the objective at the start design. "
          "ERT (expected running time, COCO): evaluations spent by all runs until they reached the target "
          "or stopped, divided by the runs that reached it (∞: none did). Rank: per cell, of the mean final "
          "BSF (1 = best, ties averaged); won: lower mean than every other entrant in the cell and every such "
          f"pair significant at Benjamini–Hochberg-adjusted p < {metrics.ALPHA} (two-sided Mann–Whitney, BH "
          "over every pair of every cell). Noise floor: the median robustness std at the runs' best designs "
          "(`python -m surge_bench.robustness`; n/a where no run has one): a Δ below it is within the "
          "objective's own noise at the optima.", ""]
    for caption, head, rows in tables(suite):
        md += [f"### {caption}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
        md.append("")
    return "\n".join(md)


def html_section(suite: Suite) -> str:
    """The same tables for index.html (figures are inline with the report's other figures)."""
    body = ['<h2 id="suite">Suite-level comparison</h2>',
            '<p class="small">Definitions: suite_table.md (target ladder, ERT, ranks, noise floor).</p>']
    for caption, head, rows in tables(suite):
        body.append('<div class="scroll">' + table._html_table(head, [[(c, False) for c in row] for row in rows],
                                                                 caption, "suite") + "</div>")
    return "\n".join(body)


def write(suite: Suite, out_dir: Path) -> None:
    """suite_table.md and the suite_*.csv frames into ``out_dir``."""
    out_dir = Path(out_dir)
    (out_dir / "suite_table.md").write_text(to_markdown(suite) + "\n")
    cols = ["run_id", "problem", "budget", "cell", "method", "label", "entrant", "seed", "level", "target",
            "evaluations", "reached", "run_evaluations"]
    suite.hits[cols].to_csv(out_dir / "suite_targets.csv", index=False)
    suite.ert.to_csv(out_dir / "suite_ert.csv", index=False)
    ranks_ = suite.ranks.assign(noise_floor=[suite.noise.get(p, np.nan) for p in suite.ranks["problem"]])
    ranks_.to_csv(out_dir / "suite_ranks.csv", index=False)
    suite.leaderboard.to_csv(out_dir / "suite_leaderboard.csv", index=False)
    problems = sorted(suite.hits["problem"].unique())
    curves = [ecdf(suite.hits).assign(scope="suite")] + [ecdf(suite.hits, p).assign(scope=p) for p in problems]
    pd.concat(curves, ignore_index=True).to_csv(out_dir / "suite_ecdf.csv", index=False)
