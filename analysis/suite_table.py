"""Suite tables and files (definitions in :mod:`analysis.suite`): suite_table.md (targets and their
rule, the IQM leaderboard and the critical-difference ranks per budget, per-cell ranks of the best
value within the budget beside the perturbation and seed-to-seed spreads, the recommendation
ranking, ERT with intervals), the same tables as an index.html section, and the tidy frames
suite_targets.csv (one row per problem and target), suite_runtimes.csv (one row per run and
target), suite_ert.csv (``ert``, ``ert_lo``, ``ert_hi``), suite_ranks.csv, suite_leaderboard.csv,
suite_cd.csv, suite_recommendation.csv, suite_ecdf.csv (the curves; ``scope`` "suite" or the
problem) and suite_ecdf_bands.csv. Each table is built once as (caption, head, rows) and
rendered to both."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import metrics, suite_targets, table
from analysis.suite import Suite, ecdf, ecdf_bands

DASH = "—"
ERT_COLUMNS = 11  # targets shown per ERT table (all are in suite_ert.csv)

RULE = ("Targets are fixed per problem, never taken from the runs of a report: a problem without a known optimum "
        "(MUPS) takes f_ref, f(x0) and its resolution r from `docs/results/suite/references.csv` "
        "(`python -m analysis.references`), and its targets are f_ref + Δ with "
        f"{suite_targets.N_TARGETS} offsets Δ log-spaced from f(x0) − f_ref (excluded: f(x0) is never a target) down "
        "to r (no target finer than the spread of the objective at the reference design); a problem with a known "
        "optimum takes COCO's f_opt + 10^k, k = 2, 1.8, ..., −8, BBOB instances pooled per function and dimension. "
        "A target is reached when a candidate's value is strictly below it. Runtime: the evaluation index of the "
        "first such candidate in population.csv (E_g − n_g + i for candidate i of generation g). Budgets in "
        "evaluations (summary.json `budget`, else the run's evaluations); a cell is a problem at one budget, and a "
        "runtime above it is not a success.")


def _num(value) -> str:
    return "n/a" if not np.isfinite(value) else table.fmt_num(value)


def _ratio(delta, spread) -> str:
    return DASH if not (np.isfinite(spread) and spread > 0 and np.isfinite(delta)) else f"{delta / spread:.2g}"


def _ert(value, lo, hi, succ, n) -> str:
    def f(v):
        return "∞" if not np.isfinite(v) else f"{v:.4g}"
    return f"{f(value)} [{f(lo)}, {f(hi)}] ({succ}/{n})" if succ else f"∞ (0/{n})"


def _shown_levels(levels) -> list:
    levels = sorted(levels)
    if len(levels) <= ERT_COLUMNS:
        return levels
    step = int(np.ceil((len(levels) - 1) / (ERT_COLUMNS - 1)))
    return levels[::step]


def tables(suite: Suite) -> list[tuple[str, list[str], list[list[str]]]]:
    """(caption, head, rows) of every suite table, in the order of suite_table.md."""
    out = []
    rows = []
    for problem, part in suite.targets.groupby("problem", sort=True):
        sp = suite.spread.loc[problem] if problem in suite.spread.index else {}
        rows.append([problem, part["source"].iloc[0], _num(part["f_x0"].iloc[0]), table.fmt_num(part["f_ref"].iloc[0]),
                     _num(part["resolution"].iloc[0]), _num(sp.get("perturbation_spread", np.nan)),
                     _num(sp.get("seed_spread", np.nan)), str(len(part)), table.fmt_num(part["delta"].max()),
                     table.fmt_num(part["delta"].min())])
    rows += [[p, "no reference (python -m analysis.references) and no known optimum: no targets", *[DASH] * 8]
             for p in suite.no_targets]
    out.append(("Targets per problem (f_ref + Δ), the resolution and the spreads",
                ["problem", "targets from", "f(x0)", "f_ref", "resolution", "perturbation spread (σ 1e-4)",
                 "seed-to-seed spread", "targets", "largest Δ", "smallest Δ"], rows))
    for budget, board in suite.leaderboard.groupby("budget", sort=True):
        out.append((f"Leaderboard at {budget:g} evaluations: IQM (rliable) of the runs' fraction of targets reached, "
                    "10–90 % stratified-bootstrap interval; cells won at BH-adjusted p < "
                    f"{metrics.ALPHA}",
                    ["entrant", "IQM [10 %, 90 %]", "runs × problems", "won", "cells won"],
                    [[e, f"{v:.3f} [{lo:.3f}, {hi:.3f}]", f"{n} × {k}", str(w), wc or DASH]
                     for e, v, lo, hi, n, k, w, wc in zip(board["entrant"], board["iqm"], board["iqm_lo"],
                                                          board["iqm_hi"], board["runs"], board["problems"],
                                                          board["won"], board["won_cells"])]))
        result, why = suite.cd.get(budget, (None, "no leaderboard"))
        if result is None:
            out.append((f"Critical difference at {budget:g} evaluations", ["note"], [[why]]))
        else:
            rk = result.rankdf
            out.append((f"Critical difference at {budget:g} evaluations (autorank: {result.omnibus} p "
                        f"{table.fmt_p(result.pvalue)}, {result.posthoc} CD {result.cd:.3g} over "
                        f"{len(result.rankdf)} entrants and the problems all ran; mean rank of the mean score, "
                        "1 = best)", ["entrant", "mean rank"],
                        [[str(e), f"{r:.2f}"] for e, r in zip(rk.index, rk["meanrank"])]))
    for cell, part in suite.ranks.groupby("cell", sort=True):
        problem = part["problem"].iloc[0]
        spread = suite.spread["perturbation_spread"].get(problem, np.nan) if len(suite.spread) else np.nan
        rows = [[e, str(n), table.fmt_bsf(m, s), _num(s), f"{r:g}", table.fmt_num(d), _ratio(d, spread),
                 DASH if b else table.fmt_p(p), table.fmt_p(q)]
                for e, n, m, s, r, d, b, p, q in zip(part["entrant"], part["n"], part["mean"], part["std"], part["rank"],
                                                      part["delta"], part["best"], part["p_bh_vs_best"],
                                                      part["p_bh_vs_floor"])]
        out.append((f"{cell}: best value within the budget (BSF ranking), perturbation spread {_num(spread)}",
                    ["entrant", "runs", "BSF at budget", "seed std", "rank", "Δ to best", "Δ / perturbation spread",
                     "p (BH) vs best", "p (BH) vs random search"], rows))
    rec = suite.recommendation
    if rec.empty:
        out.append(("Recommendation ranking", ["note"],
                    [["no run has a recommendation.json (python -m surge_bench.robustness writes it): BSF ranking only"]]))
    else:
        for cell, part in rec.groupby("cell", sort=True):
            out.append((f"{cell}: recommendation ranking, the best design under a tolerance of "
                        f"{part['tolerance'].iloc[0]} of each nominal ({part['draws'].iloc[0]} common draws)",
                        ["entrant", "runs with the file", "best design under tolerance", "rank", "Δ to best",
                         "p (BH) vs best", "best design, held-out starts", "final mean under tolerance"],
                        [[e, f"{w}/{n}", table.fmt_bsf(m, s), f"{r:g}", table.fmt_num(d),
                          DASH if b else table.fmt_p(p), _num(h), _num(mt)]
                         for e, w, n, m, s, r, d, b, p, h, mt in zip(
                             part["entrant"], part["with_file"], part["runs"], part["mean"], part["std"],
                             part["rank"], part["delta"], part["best"], part["p_bh_vs_best"], part["heldout"],
                             part["mean_tolerance"])]))
    order = {e: i for i, (e, *_) in enumerate(suite.entrants)}
    for cell, part in suite.ert.groupby("cell", sort=True):
        shown = _shown_levels(part["level"].unique())
        deltas = part.drop_duplicates("level").set_index("level")["delta"]
        rows = []
        for entrant, e_part in sorted(part.groupby("entrant", sort=False), key=lambda t: order.get(t[0], 0)):
            e_part = e_part.set_index("level").loc[shown]
            rows.append([entrant, *[_ert(v, lo, hi, s, n) for v, lo, hi, s, n in
                                    zip(e_part["ert"], e_part["ert_lo"], e_part["ert_hi"], e_part["successes"],
                                        e_part["runs"])]])
        out.append((f"{cell}: ERT in evaluations [10 %, 90 % bootstrap] (runs that reached the target / runs), "
                    f"{len(shown)} of {len(deltas)} targets", ["entrant", *[f"Δ {deltas[lv]:.3g}" for lv in shown]],
                    rows))
    return out


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def to_markdown(suite: Suite) -> str:
    """suite_table.md: the rule and definitions, then every table of :func:`tables`."""
    md = ["# Suite-level comparison", "", RULE, "",
          "ERT (expected running time, COCO): evaluations spent by all runs until they reached the target or their "
          "budget, divided by the runs that reached it (∞: none did), with COCO's bootstrap (runs resampled, "
          "cocopp.toolsstats.draw with sp) 10–90 % interval. Score of a run: the fraction of its problem's targets "
          "reached within the budget; leaderboard: rliable's IQM of the scores over the problems every entrant ran, "
          "stratified bootstrap. Per cell: rank of the mean best value within the budget (1 = best, ties averaged); "
          "won: lower mean than every other entrant and every such pair at Benjamini–Hochberg-adjusted p < "
          f"{metrics.ALPHA} (two-sided Mann–Whitney, BH over every pair of every cell). Perturbation spread: the "
          "median robustness std at the runs' best designs (`python -m surge_bench.robustness`, σ 1e-4 normalised; "
          "the old tables' \"noise floor\"); seed-to-seed spread: the median std of the best value over seeds.", ""]
    for caption, head, rows in tables(suite):
        md += [f"### {caption}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
        md.append("")
    return "\n".join(md)


def html_section(suite: Suite) -> str:
    """The same tables for index.html (figures are inline with the report's other figures)."""
    body = ['<h2 id="suite">Suite-level comparison</h2>', f'<p class="small">{RULE}</p>']
    for caption, head, rows in tables(suite):
        body.append('<div class="scroll">' + table._html_table(head, [[(c, False) for c in row] for row in rows],
                                                                 caption, "suite") + "</div>")
    return "\n".join(body)


def write(suite: Suite, out_dir: Path) -> None:
    """suite_table.md and the suite_*.csv frames into ``out_dir``."""
    out_dir = Path(out_dir)
    (out_dir / "suite_table.md").write_text(to_markdown(suite) + "\n")
    suite.targets.to_csv(out_dir / "suite_targets.csv", index=False)
    cols = ["run_id", "problem", "budget", "cell", "method", "label", "entrant", "seed", "level", "delta", "target",
            "evaluations", "reached", "spent"]
    suite.hits[cols].to_csv(out_dir / "suite_runtimes.csv", index=False)
    suite.ert.to_csv(out_dir / "suite_ert.csv", index=False)
    sp = suite.spread
    ranks_ = suite.ranks.assign(
        perturbation_spread=[sp["perturbation_spread"].get(p, np.nan) for p in suite.ranks["problem"]],
        seed_spread=[sp["seed_spread"].get(p, np.nan) for p in suite.ranks["problem"]])
    ranks_.to_csv(out_dir / "suite_ranks.csv", index=False)
    suite.leaderboard.to_csv(out_dir / "suite_leaderboard.csv", index=False)
    cd = []
    for budget, (result, _) in sorted(suite.cd.items()):
        if result is not None:
            cd.append(result.rankdf[["meanrank"]].rename_axis("entrant").reset_index().assign(
                budget=budget, cd=result.cd, omnibus=result.omnibus, pvalue=result.pvalue))
    (pd.concat(cd, ignore_index=True) if cd else pd.DataFrame(columns=["entrant", "meanrank", "budget", "cd"])
     ).to_csv(out_dir / "suite_cd.csv", index=False)
    suite.recommendation.to_csv(out_dir / "suite_recommendation.csv", index=False)
    problems = sorted(suite.hits["problem"].unique())
    curves = [ecdf(suite.hits).assign(scope="suite")] + [ecdf(suite.hits, p).assign(scope=p) for p in problems]
    pd.concat(curves, ignore_index=True).to_csv(out_dir / "suite_ecdf.csv", index=False)
    ecdf_bands(suite.hits).assign(scope="suite").to_csv(out_dir / "suite_ecdf_bands.csv", index=False)
