"""Orchestration: load → metrics → tables and figures → report folder.

Every *problem* (objective plus the ``objective.*`` keys that differ between its runs, e.g.
``rosenbrock (surrogate.angle_deg=30)``; :mod:`analysis.load`) is a facet: its own section in
table.md / table.tex (Table II, then the per-term cost of the best designs where population.csv
has ``term_<t>`` columns) and its own figures: ``bsf_`` (vs generation), ``bsf_evals_`` (vs
cumulative evaluations), ``params_``, ``ecdf_``, ``terms_`` and, for UPS parameters, ``spring_``.
When an objective's problems differ in one numeric key, ``bias_<key>`` sums the sweep up.

Writes ``index.html`` (everything on one self-contained page, :mod:`analysis.html_report`),
``table.md``, ``table.tex``, ``figures.md`` (one caption line per figure, and a line for
every figure skipped and why), ``runs.md`` (every run with its status and error, the ones left
out of the statistics first), the figures (PNG + PDF) and the tidy frames as CSV
(``runs.csv``, ``finals.csv``, ``summary.csv``, ``bsf_curves.csv``, ``bsf_evals.csv``,
``bias.csv``, ``terms.csv``, ``robust.csv``), and ``methods.csv``: each method's label, colour and
order as the figures use them (from its optimizer YAML's ``display`` block, recorded in summary.json).
Runs scored by ``python -m surge_bench.robustness`` get a robust-score table per problem (raw BSF
beside the perturbation mean, ranked on both). When the runs span several problems, the suite-level
comparison (:mod:`analysis.suite`: target ladder, runtime ECDF, ERT, leaderboard, noise floor) adds
``suite_table.md``, ``suite_*.csv`` and the ``suite_ecdf*`` figures.
"""
from __future__ import annotations

import functools
import multiprocessing
import os
import sys
import traceback
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from analysis import (
    fig_bias,
    fig_bsf,
    fig_ecdf,
    fig_landscape,
    fig_params,
    fig_spring,
    fig_suite_ecdf,
    fig_terms,
    html_report,
    load,
    metrics,
    query,
    style,
    suite,
    suite_table,
    table,
)
from analysis import references as references_mod
from surge_bench import robustness

MAX_PROBLEM_FIGURES = 12  # per-problem figures drawn when --problems names none


@dataclass
class Report:
    out_dir: Path
    records: load.Records
    summary: pd.DataFrame
    figures: list[style.Written] = field(default_factory=list)
    terms: pd.DataFrame = field(default_factory=pd.DataFrame)  # metrics.term_summary per problem
    robust: pd.DataFrame = field(default_factory=pd.DataFrame)  # metrics.robust_summary per problem
    robust_settings: dict = field(default_factory=dict)  # k, sigma, seed of the robust scores shown
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (figure, reason)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (figure, error)
    baseline: str = style.DEFAULT_BASELINE  # optimizer config name of the rank test's baseline
    at_generations: pd.DataFrame | None = None  # metrics.bsf_at_generations, when asked for
    suite: suite.Suite | None = None  # the suite-level comparison, when the runs span several problems

    def at_generations_of(self, problem: str) -> pd.DataFrame | None:
        """The at-generations rows of one problem (None when not asked for or none reached)."""
        at = self.at_generations
        part = style.select_problem(at, problem) if at is not None and not at.empty else None
        return part if part is not None and not part.empty else None


def _draw(make) -> tuple:
    """("ok", Written) | ("skip", why) | ("fail", error, traceback text) of one figure function: absent
    inputs are a skip, anything else is reported and the report goes on."""
    try:
        return ("ok", make())
    except style.SkipFigure as exc:
        return ("skip", str(exc))
    except Exception as exc:  # one broken figure must not cost the tables and the other figures
        return ("fail", f"{type(exc).__name__}: {exc}", traceback.format_exc())


def _apply(report: Report, name: str, outcome: tuple) -> None:
    if outcome[0] == "ok":
        report.figures.append(outcome[1])
    elif outcome[0] == "skip":
        report.skipped.append((name, outcome[1]))
    else:
        report.failed.append((name, outcome[1]))
        print(outcome[2], end="", file=sys.stderr)


def _in_formats(exts: tuple, make):
    with style.formats(exts):
        return make()


MIN_PARALLEL_FIGURES = 8  # fewer figures are drawn in this process: forking would cost more than it saves
_PENDING: list = []  # the figure functions a forked worker draws (by index; fork copies them)


def _draw_pending(i: int) -> tuple:
    return _draw(_PENDING[i])


def default_jobs() -> int:
    """Processes that draw the figures by default: the cores this process may use, at most 4."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(4, cores))


@dataclass
class FigureQueue:
    """The report's figures and the notes about them, in report order, drawn at the end: in this
    process, or by ``jobs`` forked workers when there are many (each figure is a function of the
    report's frames alone, so a worker draws the very same file; results are taken in order)."""

    entries: list = field(default_factory=list)  # ("draw", name, make) | ("skip", name, why) | ("fail", name, error)

    def draw(self, name: str, make, exts=style.FORMATS) -> None:
        """Queue a figure function; ``exts``: the files it writes (:func:`analysis.style.formats`)."""
        self.entries.append(("draw", name, make if tuple(exts) == style.FORMATS else
                             functools.partial(_in_formats, tuple(exts), make)))

    def skip(self, name: str, why: str) -> None:
        self.entries.append(("skip", name, why))

    def fail(self, name: str, error: str) -> None:
        self.entries.append(("fail", name, error))

    def run(self, report: Report, jobs: int = 1) -> None:
        """Draw the queued figures (``jobs`` > 1: in forked workers when there are at least
        :data:`MIN_PARALLEL_FIGURES`) and record every entry in ``report``, in queue order."""
        draws = [e[2] for e in self.entries if e[0] == "draw"]
        progress = tqdm(total=len(draws), desc="analysis: figures", unit="figure", disable=None, leave=False)
        outcomes = (self._parallel(draws, jobs, progress) if jobs > 1 and len(draws) >= MIN_PARALLEL_FIGURES
                    else None)
        done = iter(outcomes or [])
        for kind, name, what in self.entries:
            if kind == "draw":
                if outcomes is None:
                    _apply(report, name, _draw(what))
                    progress.update()
                else:
                    _apply(report, name, next(done))
            elif kind == "skip":
                report.skipped.append((name, what))
            else:
                report.failed.append((name, what))
        progress.close()
        self.entries = []

    @staticmethod
    def _parallel(draws: list, jobs: int, progress) -> list | None:
        """Every figure's outcome, drawn by forked workers; None where forking is not available or a
        worker died (the figures are then drawn here)."""
        global _PENDING
        if "fork" not in multiprocessing.get_all_start_methods():
            return None
        _PENDING = draws
        try:
            with warnings.catch_warnings(), ProcessPoolExecutor(
                    min(jobs, len(draws)), mp_context=multiprocessing.get_context("fork")) as pool:
                # Python >= 3.12 warns about forking a process with threads (pyarrow's, BLAS's): the
                # workers only draw with matplotlib and numpy, and a dead one sends the figures back here
                warnings.simplefilter("ignore", DeprecationWarning)
                outcomes = []
                for outcome in pool.map(_draw_pending, range(len(draws))):
                    outcomes.append(outcome)
                    progress.update()
                return outcomes
        except (BrokenProcessPool, OSError):
            progress.reset()
            return None
        finally:
            _PENDING = []


def _problem_params(runs: pd.DataFrame, problem: str) -> tuple[tuple, tuple]:
    part = style.select_problem(runs, problem)
    if part.empty:
        return (), ()
    row = part.iloc[0]
    return tuple(row["params"]), tuple(row["units"])


def problems_in_order(runs: pd.DataFrame) -> list[tuple[str, str, str]]:
    """(problem, objective, problem_variant) of the runs frame, sorted (objective, then values)."""
    runs = metrics.with_problem(runs)
    variants = runs["problem_variant"] if "problem_variant" in runs else pd.Series("", index=runs.index)
    triples = {(p, o, v) for p, o, v in zip(runs["problem"], runs["objective"], variants)}
    return sorted(triples, key=lambda t: style.problem_sort_key(t[1], t[2]))


def build(paths, out_dir, statuses=(load.STATUS_COMPLETE,), baseline: str = style.DEFAULT_BASELINE,
          n_boot: int = 10_000, seed: int = 0, evals_logx: bool | None = None,
          bsf_logy: bool | None = None, robust: dict | None = None, where: str | None = None,
          at_generations=(), references=None, figure_problems=None,
          max_problem_figures: int = MAX_PROBLEM_FIGURES, jobs: int = 1) -> Report:
    """``evals_logx``: log x-axis of the BSF-vs-evaluations figures (None: when they span 2 decades);
    ``bsf_logy``: log y-axis of both BSF figures (None: when the mean curves span 3 decades);
    ``robust``: {k, sigma, seed} of the robust scores to show (None: the defaults of
    conf/robustness.yaml);
    ``where``: a SQL condition on :mod:`analysis.query`'s ``runs`` table (e.g. ``optimizer.eta0 = 0.3``)
    that selects the runs (raises :class:`analysis.query.QueryError` when DuckDB refuses it);
    ``at_generations``: generations at which to compare the BSF as well (a table per problem in
    table.md, ``bsf_at_generations.csv``; none by default);
    ``references``: the suite's reference file (None: docs/results/suite/references.csv);
    ``figure_problems``: the problems that get per-problem figures (None: the first
    ``max_problem_figures`` in order; suite-level figures always);
    ``jobs``: processes that draw the figures (:class:`FigureQueue`; 1: this one, the default)."""
    out_dir = Path(out_dir)
    selected = query.select_run_ids(where, paths) if where else None  # a bad condition fails before any work
    out_dir.mkdir(parents=True, exist_ok=True)
    records = load.load(paths, statuses=tuple(statuses))
    if selected is not None:
        records = query.restrict(records, selected)
    sel = records.selected()
    all_runs = records.runs
    finals = metrics.run_finals(sel.generations, sel.population)
    summary = metrics.summarise(sel.runs, finals, baseline=baseline, n_boot=n_boot, seed=seed)
    best = metrics.best_terms(sel.population, sel.runs)
    report = Report(out_dir=out_dir, records=records, summary=summary, terms=metrics.term_summary(best),
                    baseline=baseline)
    _add_robust(report, sel.runs, finals, baseline, robust)
    report.at_generations = (metrics.bsf_at_generations(sel.generations, sel.runs, at_generations, baseline)
                             if at_generations else None)

    problems = problems_in_order(sel.runs)
    curves = metrics.bsf_curves(sel.generations, sel.runs)
    ecurves = metrics.bsf_vs_evaluations(sel.generations, sel.runs)
    targets = metrics.ecdf_targets(finals, sel.runs)
    if len(problems) < 2:  # its ECDF figure is the only reader (one ECDF definition per folder)
        ecdf = metrics.ecdf(metrics.evaluations_to_target(sel.generations, sel.runs, targets))
    figures = FigureQueue()
    drawn = figure_set(problems, figure_problems, max_problem_figures)
    exts = preview_formats(len(problems), figure_problems, max_problem_figures)
    if len(drawn) < len(problems):
        figures.skip(f"per-problem figures of {len(problems) - len(drawn)} problems",
                     f"drawn for {len(drawn)} (--problems names them; at most {max_problem_figures} by default"
                     + (", as PNG previews: --problems adds their PDFs)" if exts != style.FORMATS else ")"))
    for problem, _, _ in [t for t in problems if t[0] in drawn]:
        params, units = _problem_params(sel.runs, problem)
        pcurves = metrics.param_curves(sel.generations, style.select_problem(sel.runs, problem), params)
        pick = functools.partial  # each figure's inputs bound now: the figures are drawn after the loop
        draw = functools.partial(figures.draw, exts=exts)
        draw(f"bsf ({problem})", pick(fig_bsf.plot_bsf, style.select_problem(curves, problem), all_runs, problem,
                                      out_dir, logy=bsf_logy))
        draw(f"bsf vs evaluations ({problem})",
             pick(fig_bsf.plot_bsf, style.select_problem(ecurves, problem), all_runs, problem, out_dir,
                  x="evaluations", logx=evals_logx, logy=bsf_logy))
        draw(f"params ({problem})", pick(fig_params.plot_params, pcurves, all_runs, problem, params, units, out_dir))
        if len(problems) < 2:  # one ECDF definition per folder: the suite's (fixed targets) when there is one
            draw(f"ecdf ({problem})",
                 pick(fig_ecdf.plot_ecdf, ecdf, all_runs, problem, targets.get(problem, []), out_dir))
        else:
            figures.skip(f"ecdf ({problem})", "the suite's ECDF with fixed targets is suite_ecdf_*")
        draw(f"terms ({problem})", pick(fig_terms.plot_terms, sel.population, sel.runs, problem, out_dir, all_runs))
        if fig_spring.eligible(params):
            draw(f"spring ({problem})",
                 pick(fig_spring.plot_spring, sel.runs, sel.generations, finals, problem, out_dir, all_runs))
        else:
            figures.skip(f"spring ({problem})", f"parameters {params} are not a subset of {fig_spring.SPRING_PARAMS}")
    if not problems:
        figures.skip("bsf, bsf vs evaluations, params, ecdf, terms, spring", "no complete runs")
    sweeps = metrics.problem_sweeps(sel.runs)
    bias = metrics.bias_points(finals, sel.runs, sweeps)
    figures.draw("bias (final BSF vs swept objective key)", functools.partial(fig_bias.plot_bias, bias, all_runs,
                                                                             out_dir))
    if not records.landscapes:
        figures.skip("landscape, gradient fields", "no landscape.csv under the given folders")
    names = [land.objective or "landscape" for land in records.landscapes]
    for i, (land, name) in enumerate(zip(records.landscapes, names)):
        suffix = f"_{names[:i].count(name) + 1}" if names.count(name) > 1 else ""  # several on one objective
        figures.draw(f"landscape ({name}{suffix})", functools.partial(
            fig_landscape.plot_landscape, land, sel.generations, sel.runs, out_dir, all_runs, suffix))
        figures.draw(f"gradient fields ({name}{suffix})",
                     functools.partial(fig_landscape.plot_gradient_fields, land, out_dir, suffix))

    _add_suite(report, figures, sel, problems, references, figure_problems, max_problem_figures)
    _write_tables(report, sel.runs, problems)
    _write_frames(report, finals, curves, ecurves, bias, best)
    figures.run(report, jobs)
    _write_figures_md(report)
    _write_runs_md(report)
    html_report.write(report, problems, sel.runs, significance_note(report.summary), where)
    return report


def preview_formats(n_problems: int, asked, bound: int) -> tuple:
    """The files of each per-problem figure: PNG and PDF, but PNG only (a preview) for the first
    ``bound`` problems drawn by default when there are more (no --problems): a report over many
    problems then spends its time on the suite-level figures, and --problems adds the PDFs."""
    return ("png",) if asked is None and n_problems > bound else style.FORMATS


def figure_set(problems, asked, bound: int) -> set:
    """The problems (labels) that get per-problem figures: those asked for, else the first ``bound``."""
    names = [p for p, _, _ in problems]
    return set(names) & set(asked) if asked is not None else set(names[:bound])


def _add_suite(report: Report, figures: FigureQueue, sel: load.Records, problems, references, asked,
               bound: int) -> None:
    """The suite-level comparison (:mod:`analysis.suite`) when the runs span two problems or more."""
    name = "suite (targets, runtime ECDF, ERT, leaderboard)"
    if len(problems) < 2:
        figures.skip(name, "the runs span one problem")
        return
    try:
        refs = None if references is None else references_mod.read(references)
        report.suite = suite.build(sel.runs, sel.generations, sel.population, report.robust_settings["key"], refs)
        suite_table.write(report.suite, report.out_dir)
    except ModuleNotFoundError as exc:  # the suite extra is not installed
        figures.skip(name, str(exc))
        return
    except Exception as exc:  # like a figure: a broken suite section must not cost the rest of the report
        report.suite = None
        figures.fail(name, f"{type(exc).__name__}: {exc}")
        traceback.print_exc(file=sys.stderr)
        return
    figures.draw("suite ecdf", functools.partial(fig_suite_ecdf.plot, report.suite, report.out_dir))
    suite_problems = [(p, "", "") for p in sorted(report.suite.hits["problem"].unique())]
    exts = preview_formats(len(suite_problems), asked, bound)
    for problem in sorted(figure_set(suite_problems, asked, bound)):
        figures.draw(f"suite ecdf ({problem})",
                     functools.partial(fig_suite_ecdf.plot, report.suite, report.out_dir, problem), exts)
    figures.draw("suite critical difference", functools.partial(fig_suite_ecdf.plot_cd, report.suite, report.out_dir))


def _add_robust(report: Report, runs: pd.DataFrame, finals: pd.DataFrame, baseline: str, settings) -> None:
    """Robust scores (surge_bench.robustness) of the selected runs, summarised per group."""
    settings = {**robustness.defaults(), **(settings or {})}
    key = robustness.settings_key(settings["k"], settings["sigma"], settings["seed"])
    scores = load.load_robustness(runs, key)
    report.robust_settings = {"k": settings["k"], "sigma": settings["sigma"], "seed": settings["seed"], "key": key}
    report.robust = metrics.robust_summary(runs, finals, scores, baseline=baseline)


def _write_tables(report: Report, runs: pd.DataFrame, problems) -> None:
    md = ["# Results (paper Table II layout)", "",
          "One section per problem (objective plus the objective.* settings that differ between runs). "
          "BSF: final best-so-far, mean ± std over seeds (std to 2 significant digits; 0 when every seed "
          "ends on the same value); L̄ − L*: final population mean minus BSF "
          "(— where a method has one candidate per generation); Time/Iter: median over runs of the "
          "median wall time per generation, with its gradient part (— for methods that compute no "
          "gradient) and evaluation part; CI: BCa bootstrap 95 % CI of the mean BSF; p: two-sided "
          f"Mann–Whitney test of the final BSF against {table.baseline_label(report.baseline)} "
          f"(`{report.baseline}`) on the same problem, p (BH): "
          "Benjamini–Hochberg adjusted over every comparison in this report; Evaluations: median "
          "objective evaluations per run (the budget). Bold: in the BSF, L̄ − L*, Time/Iter and t_grad "
          "columns, the best method and every method not significantly different from it "
          f"(Mann–Whitney, BH-adjusted over the column, α = {metrics.ALPHA}). "
          f"Numbers: {table.SIG_DIGITS} significant digits, scientific below 1e-3 and from 1e5.", "",
          significance_note(report.summary), ""]
    tex = ["% generated by python -m analysis; needs \\usepackage{booktabs,graphicx}", ""]
    if report.summary.empty:
        md.append("No complete runs.")
    for problem, objective, variant in problems if not report.summary.empty else []:
        part = style.select_problem(report.summary, problem)
        if part.empty:
            continue
        params, _ = _problem_params(runs, problem)
        md.append(table.to_markdown(part, objective, params, variant, baseline=report.baseline))
        tex.append(table.to_latex(part, objective, params, variant, baseline=report.baseline))
        terms = style.select_problem(report.terms, problem) if not report.terms.empty else report.terms
        ids = style.select_problem(runs, problem)["run_id"]
        columns = metrics.term_columns(report.records.population, ids) if not terms.empty else []
        if columns:
            md.append(table.terms_to_markdown(terms, columns, objective, variant))
            tex.append(table.terms_to_latex(terms, columns, objective, variant))
        robust = style.select_problem(report.robust, problem) if not report.robust.empty else report.robust
        if not robust.empty:
            k, sigma = report.robust_settings["k"], report.robust_settings["sigma"]
            md.append(table.robust_to_markdown(robust, objective, variant, k, sigma))
            tex.append(table.robust_to_latex(robust, objective, variant, k, sigma))
        at = report.at_generations_of(problem)
        if at is not None:
            md.append(table.at_generations_to_markdown(at, objective, variant, baseline=report.baseline))
    if not report.summary.empty and report.robust.empty:
        md.append(f"No robust scores ({report.robust_settings.get('key')}) yet: "
                  "`python -m surge_bench.robustness <these folders>` adds them.")
    (report.out_dir / "table.md").write_text("\n".join(md) + "\n")
    (report.out_dir / "table.tex").write_text("\n".join(tex) + "\n")


def significance_note(summary: pd.DataFrame, alpha: float = metrics.ALPHA) -> str:
    """What the seeds can and cannot show: the smallest possible p, Bonferroni vs BH counts."""
    if summary.empty or "p_value" not in summary:
        return ""
    p = summary["p_value"].to_numpy(float)
    tested = summary[np.isfinite(p)]
    if tested.empty:
        return "No method was compared with the baseline (no baseline runs on the same problem)."
    m = len(tested)
    floor = min(metrics.min_rank_sum_p(int(a), int(b)) for a, b in zip(tested["seeds"], tested["baseline_seeds"]))
    raw = int((tested["p_value"] < alpha).sum())
    bh = int((tested["p_bh"] < alpha).sum())
    bonf = int((tested["p_value"] < alpha / m).sum())
    seeds = sorted(set(tested["seeds"].astype(int)) | set(tested["baseline_seeds"].astype(int)))
    text = (f"**What {'/'.join(map(str, seeds))} seeds can show.** {m} comparison{'s' if m > 1 else ''} "
            f"against the baseline; {raw} with p < {alpha}, {bh} after Benjamini–Hochberg (false discovery "
            f"rate {alpha}), {bonf} after Bonferroni (p < {alpha}/{m} = {alpha / m:.2g}). "
            f"The smallest two-sided Mann–Whitney p these sample sizes can give (exact test, no ties) is {floor:.2g}")
    if floor >= alpha / m:
        text += ", above the Bonferroni threshold: no comparison can pass it, whatever the data"
    text += (". A rank test on this many seeds detects only differences that separate the seeds almost "
             "completely; a difference smaller than the seed-to-seed spread stays undetected, and a "
             "non-significant p is no evidence that two methods are equal.")
    return text


def _write_figures_md(report: Report) -> None:
    lines = ["# Figures", ""]
    for fig in report.figures:
        links = ", ".join(f"[{p.suffix[1:]}]({p.name})" for p in fig.paths)
        lines.append(f"- **{fig.stem}** ({links}): {fig.caption}")
    if report.skipped:
        lines += ["", "## Skipped", ""] + [f"- {name}: {why}" for name, why in report.skipped]
    if report.failed:
        lines += ["", "## Failed", ""] + [f"- {name}: {err}" for name, err in report.failed]
    (report.out_dir / "figures.md").write_text("\n".join(lines) + "\n")


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return ""
    return str(value).replace("|", "\\|").replace("\n", " ")


def _write_runs_md(report: Report) -> None:
    records = report.records
    runs, left = records.runs, records.not_selected()
    cols = ["status", "label", "problem", "seed", "generations_done", "generations_planned", "error", "path"]

    def rows(frame):
        out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for _, r in frame.iterrows():
            seed = "" if r["seed"] != r["seed"] else int(r["seed"])
            vals = [r["status"], r["label"], r["problem"], seed, r["generations_done"],
                    r["generations_planned"], r["error"], r["path"]]
            out.append("| " + " | ".join(_cell(v) for v in vals) + " |")
        return out

    lines = ["# Runs", "", f"{len(runs)} run folders found; {len(runs) - len(left)} used in the statistics "
             f"(status in {list(records.statuses)}); {len(left)} left out.", ""]
    if len(left):
        lines += ["## Left out of the statistics (incomplete, failed, unreadable)", ""] + rows(left) + [""]
    lines += ["## All runs", ""] + rows(runs) + [""]
    if records.record_issues:
        lines += ["## Record issues (corrupt folders, dropped rows, interrupted runs, the sweep plan)", ""] + [
            f"- `{where}`: {_cell(what)}" for where, what in records.record_issues] + [""]
    if records.landscapes or records.landscape_issues:
        lines += ["## Landscape records", ""] + [
            f"- `{land.path}`: objective `{land.objective or '?'}`, parameters {land.params}, "
            f"{len(land.frame)} grid points" for land in records.landscapes] + [
            f"- `{path}`: not usable: {why}" for path, why in records.landscape_issues] + [""]
    (report.out_dir / "runs.md").write_text("\n".join(lines))


def _write_frames(report: Report, finals: pd.DataFrame, curves: pd.DataFrame, ecurves: pd.DataFrame,
                  bias: pd.DataFrame, best: pd.DataFrame) -> None:
    runs = report.records.runs.drop(columns=["best_design", "problem_config"]).copy()
    runs["params"] = runs["params"].map(" ".join)
    runs["units"] = runs["units"].map(" ".join)
    runs.to_csv(report.out_dir / "runs.csv", index=False)
    finals.to_csv(report.out_dir / "finals.csv", index=False)
    report.summary.to_csv(report.out_dir / "summary.csv", index=False)
    curves.to_csv(report.out_dir / "bsf_curves.csv", index=False)
    ecurves.to_csv(report.out_dir / "bsf_evals.csv", index=False)
    bias.to_csv(report.out_dir / "bias.csv", index=False)
    best.to_csv(report.out_dir / "terms.csv", index=False)
    report.robust.to_csv(report.out_dir / "robust.csv", index=False)
    if report.at_generations is not None:
        report.at_generations.to_csv(report.out_dir / "bsf_at_generations.csv", index=False)
    methods = sorted(set(report.records.runs["method"]), key=style.method_rank) if len(report.records.runs) else []
    colours = style.method_colours(methods)
    pd.DataFrame([dict(method=m, label=style.method_label(m), colour=colours[m], order=style.display(m).order)
                  for m in methods], columns=["method", "label", "colour", "order"]).to_csv(
        report.out_dir / "methods.csv", index=False)
