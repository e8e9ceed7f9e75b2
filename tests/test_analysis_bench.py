"""The analysis at scale (issue 34): ``python -m analysis.bench`` and what makes the analysis fast
without changing its numbers: the direct record readers against surge_bench.records' careful ones,
the vectorised ERT against the per-group loop, the figure queue (forked workers draw the same files,
in report order), PNG previews for a bounded set of per-problem figures. No timing is asserted here:
the 60 s bar is the bench's to check."""
from __future__ import annotations

import functools
import json
import os

import numpy as np
import pandas as pd
import pytest
from conftest import run_cli

from analysis import bench, load, metrics, report, style, suite, suite_stats, synthetic_runs
from surge_bench import records
from surge_bench.records import CorruptRecord

# ---------------------------------------------------------------- python -m analysis.bench


def test_bench_times_the_whole_analysis_and_writes_its_json(tmp_path):
    out, keep = tmp_path / "b" / "bench.json", tmp_path / "kept"
    res = run_cli(["--runs", "8", "--problems", "2", "--out", str(out), "--keep", str(keep), "--jobs", "1"],
                  cwd=tmp_path, module="analysis.bench")
    assert res.returncode == 0, res.stderr
    d = json.loads(out.read_text())
    assert d["kind"] == "analysis_bench" and (d["runs"], d["problems"]) == (8, 2) and d["returncode"] == 0
    assert d["command"] == f"python -m analysis {keep / 'runs'} --out {keep / 'report'} --jobs 1"
    assert d["wall_s"] > 0 and d["user_s"] > 0 and d["sys_s"] >= 0
    assert d["cpu_s"] == pytest.approx(d["user_s"] + d["sys_s"], abs=2e-3)
    assert d["bar_s"] == 60 and d["met"] == (d["wall_s"] <= 60)
    assert d["generate"]["wall_s"] > 0 and d["generate"]["cpu_s"] > 0
    assert d["cpu_count"] >= 1 and len(d["loadavg_start"]) == len(d["loadavg_end"]) == 3
    assert d["git_commit"] and d["versions"]["python"] and d["started"]
    assert d["kept"] == str(keep)
    # 2 problems x 4 methods, one seed each: the report's problems are the two (function, dim) pairs at instance 1
    rep = keep / "report"
    pngs = sorted(p.stem for p in rep.glob("*.png"))
    assert d["figures"] == len(pngs) == d["per_problem_figures"] + d["suite_figures"] + d["other_figures"]
    assert d["suite_figures"] == len({"suite_ecdf", "suite_cd"} & set(pngs)) >= 1
    assert d["pdfs"] == len(list(rep.glob("*.pdf"))) == len(pngs)  # 2 problems: within the bound, PDFs too
    assert d["missing_suite_files"] == [] and d["suite_files"] == list(bench.SUITE_FILES)
    for name in d["suite_files"]:
        assert (rep / name).is_file() and (rep / name).stat().st_size > 0
    assert len(list((keep / "runs").iterdir())) == 8
    assert "analysis wall" in res.stdout and "user + sys" in res.stdout and str(out) in res.stdout


def test_bench_refuses_bad_input_in_one_line(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    for args, field in ((["--runs", "0"], "--runs"), (["--problems", "121"], "--problems"),
                        (["--jobs", "0"], "--jobs"), (["--keep", str(tmp_path / "full")], "--keep")):
        res = run_cli(args + ["--out", str(tmp_path / "o.json")], cwd=tmp_path, module="analysis.bench")
        assert res.returncode == 2, (args, res.stderr)
        assert field in res.stderr.strip().splitlines()[-1] and "Traceback" not in res.stderr
    assert not (tmp_path / "o.json").exists()
    res = run_cli([str(tmp_path), "--jobs", "0"], cwd=tmp_path, module="analysis")
    assert res.returncode == 2 and res.stderr.strip().splitlines()[-1].endswith("--jobs: must be an integer >= 1, got 0")


def test_synthetic_runs_are_the_record_format_and_deterministic(tmp_path):
    assert synthetic_runs.write_runs(tmp_path / "a", runs=9, problems=2) == 9
    synthetic_runs.write_runs(tmp_path / "b", runs=9, problems=2)
    rec = load.load([tmp_path / "a"])
    assert len(rec.runs) == 9 and set(rec.runs["status"]) == {"complete"} and not rec.record_issues
    assert set(rec.runs["method"]) == set(synthetic_runs.METHODS)
    for a in sorted((tmp_path / "a").iterdir()):
        for name in ("summary.json", "generations.csv", "population.csv"):
            assert (a / name).read_bytes() == (tmp_path / "b" / a.name / name).read_bytes()
    res = run_cli([str(tmp_path / "c"), "--runs", "0"], cwd=tmp_path, module="analysis.synthetic_runs")
    assert res.returncode == 2 and "--runs" in res.stderr.strip().splitlines()[-1]


# ---------------------------------------------------------------- the direct readers give what the careful ones give

GOOD = "generation,index,x0,fitness,flagged,reason\n0,0,0.5,1.25,0,\n0,1,-1,2e-3,1,too far\n1,0,3,inf,0,\n"
CSVS = {
    "plain": GOOD,
    "ints only": "generation,evaluations,bsf\n0,16,3\n1,32,2\n",
    "no reasons": "generation,index,fitness,reason\n0,0,1.5,\n0,1,2.5,\n",
    "torn last row": GOOD + "2,0,1",
    "partial last row": GOOD + "2,0\n",
    "quoted": 'generation,index,fitness,reason\n0,0,1.5,"a, b"\n',
    "carriage returns": GOOD.replace("\n", "\r\n"),
    "blank line": GOOD.replace("\n0,1", "\n\n0,1"),
    "header only": "generation,index,fitness\n",
    "header cut": "generation,index,fitn",
    "non-numeric": "generation,index,fitness\n0,0,abc\n",
    "repeated column": "generation,fitness,fitness\n0,1,2\n",
    "empty column name": "generation,,fitness\n0,1,2\n",
    "no key": "index,fitness\n0,1\n",
    "bad row inside": "generation,fitness\n0,1,2\n1,2\n",
    "empty cell": "generation,fitness,sigma\n0,1,\n1,2,0.5\n",
    "nul byte": "generation,fitness\n0,1\x00\n",
    "one column": "generation\n0\n1\n",
    "bom": "\ufeffgeneration,fitness\n0,1\n",
    "bools": "generation,flagged\n0,True\n1,False\n",
    "spaces": "generation, fitness\n0, 1.5\n",
}


def _outcome(read, path):
    notes = []
    try:
        return read(path, notes, key="generation"), notes, None
    except CorruptRecord as exc:
        return None, notes, str(exc)


@pytest.mark.parametrize("case", sorted(CSVS))
def test_direct_csv_reader_is_the_careful_one(tmp_path, case):
    path = tmp_path / "population.csv"
    path.write_bytes(CSVS[case].encode())
    fast, careful = _outcome(load.read_csv, path), _outcome(records.read_csv, path)
    assert fast[1:] == careful[1:]  # the same notes, the same refusal
    if careful[0] is not None:
        pd.testing.assert_frame_equal(fast[0], careful[0], check_exact=True)


YAMLS = {
    "plain": "seed: 3\ngenerations: 10\noptimizer:\n  name: cmaes\n  sigma0: 1e-3\n  popsize: 16\n",
    "floats and specials": "a: 1e-3\nb: .inf\nc: -.5\nd: 1_000\ne: 0x10\nf: null\ng: ~\nh: yes\ni: '1e-3'\n",
    "timestamp": "when: 2026-01-01\nat: 2026-01-01 10:00:00\n",
    "lists": "overrides: [a, 1, 2.5, {k: v}]\nnested:\n  - x: 1\n  - [1, 2]\n",
    "interpolation": "a: 3\nb: ${a}\n",
    "missing": "a: ???\n",
    "duplicate": "a: 1\na: 2\n",
    "invalid": "a: [1, 2\n",
    "not a mapping": "- 1\n- 2\n",
    "empty": "",
    "int keys": "1: a\n2: b\n",
    "merge": "base: &b {x: 1}\nchild:\n  <<: *b\n  y: 2\n",
    "escaped": "a: \\${b}\n",
    "unicode": "label: 'σ = 0.1 – ok'\n",
}


@pytest.mark.parametrize("case", sorted(YAMLS))
def test_direct_config_reader_is_omegaconfs(tmp_path, case):
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text(YAMLS[case])

    def outcome(read):
        try:
            return read(tmp_path), None
        except CorruptRecord as exc:
            return None, str(exc)
    fast, careful = outcome(load.read_config), outcome(records.read_config)
    assert fast == careful and repr(fast) == repr(careful)


def test_loading_synthetic_and_harness_records_is_unchanged(tmp_path):
    """load.load on many runs of mixed dimensions, and on a corrupt and a torn one, equals loading
    every file with surge_bench.records' readers (run rows, frames, issues)."""
    synthetic_runs.write_runs(tmp_path, runs=24, problems=6)
    runs = sorted(tmp_path.iterdir())
    (runs[0] / "population.csv").write_text((runs[0] / "population.csv").read_text() + "9,0,1")  # torn
    (runs[1] / "generations.csv").write_text("generation,bsf\n0,abc\n")  # corrupt
    fast = load.load([tmp_path])
    original = load.read_csv, load.read_config
    try:
        load.read_csv, load.read_config = records.read_csv, records.read_config
        careful = load.load([tmp_path])
    finally:
        load.read_csv, load.read_config = original
    for name in ("runs", "generations", "population"):
        pd.testing.assert_frame_equal(getattr(fast, name), getattr(careful, name), check_exact=True)
    assert fast.record_issues == careful.record_issues and len(fast.record_issues) == 2
    assert "corrupt" in set(fast.runs["status"])


# ---------------------------------------------------------------- ERT and statistics: the same numbers


def _ert_per_group(hits, n_boot, seed):
    """The ERT table as analysis.suite computed it before it was vectorised: one group at a time."""
    rows, draws = [], {}
    for (cell, problem, budget, entrant, level), part in hits.groupby(suite.ERT_KEYS, sort=False):
        spent = np.where(part["reached"], part["evaluations"], part["spent"]).astype(float)
        reached = part["reached"].to_numpy(bool)
        if len(part) not in draws:
            draws[len(part)] = suite_stats.resample_indices(len(part), n_boot, seed)
        lo, hi = suite_stats.ert_interval(spent, reached, draws[len(part)])
        rows.append(dict(cell=cell, problem=problem, budget=budget, entrant=entrant, level=level,
                         delta=float(part["delta"].iloc[0]), target=float(part["target"].iloc[0]),
                         ert=suite_stats.ert_point(spent, reached), ert_lo=lo, ert_hi=hi,
                         successes=int(reached.sum()), runs=len(part)))
    return pd.DataFrame(rows, columns=suite.ERT_COLUMNS)


def test_vectorised_ert_equals_the_per_group_bootstrap():
    rng = np.random.default_rng(7)
    rows = []
    for c in range(30):
        n = int(rng.integers(1, 21))  # cells of many sizes (past numpy's 8-wide summation), some of one run
        for e in ("A", "B"):
            for level in range(5):
                for r in range(n):
                    reached = bool(rng.random() < 0.5)
                    rows.append(dict(cell=f"p{c}, 100 evals", problem=f"p{c}", budget=100.0, entrant=e, level=level,
                                     delta=10.0 ** -level, target=10.0 ** -level, reached=reached,
                                     evaluations=float(rng.uniform(1, 100)) if reached else np.inf,
                                     spent=float(rng.uniform(50, 100)), run_id=f"{c}{e}{r}"))
    hits = pd.DataFrame(rows)
    hits.loc[hits.sample(15, random_state=1).index, "spent"] = np.nan  # cocopp drops NaN: those groups go one by one
    for n_boot, seed in ((200, 0), (333, 5)):
        pd.testing.assert_frame_equal(suite.ert(hits, n_boot, seed), _ert_per_group(hits, n_boot, seed),
                                      check_exact=True)
    assert suite.ert(hits.iloc[0:0]).empty


def test_column_statistics_at_once_equal_the_per_column_ones():
    rng = np.random.default_rng(3)
    for shape in ((1, 4), (2, 3), (7, 11)):
        M = rng.lognormal(size=shape)
        fast = metrics._nan_stats(M)
        for j in range(shape[1]):
            v = M[:, j]
            assert fast["mean"][j] == v.mean() and fast["median"][j] == np.median(v)
            assert (fast["q25"][j], fast["q75"][j]) == tuple(np.quantile(v, [0.25, 0.75]))
            assert fast["std"][j] == v.std(ddof=1) if v.size > 1 else np.isnan(fast["std"][j])
        assert (fast["n"] == shape[0]).all()


# ---------------------------------------------------------------- figures: queue, workers, previews


def _report(tmp_path, name, **kw):
    rep = report.build([tmp_path / "runs"], tmp_path / name, n_boot=50, **kw)
    files = {p.name: p.read_bytes() for p in sorted((tmp_path / name).iterdir())
             if p.suffix not in (".pdf", ".html")}  # PDFs and index.html carry their creation time
    return rep, files


def test_forked_workers_draw_the_same_files_in_report_order(tmp_path, monkeypatch):
    synthetic_runs.write_runs(tmp_path / "runs", runs=12, problems=3)
    serial, serial_files = _report(tmp_path, "serial", jobs=1)
    monkeypatch.setattr(report, "MIN_PARALLEL_FIGURES", 1)
    forked, forked_files = _report(tmp_path, "forked", jobs=2)
    assert len(serial.figures) >= 8
    assert [f.stem for f in forked.figures] == [f.stem for f in serial.figures]
    assert [f.caption for f in forked.figures] == [f.caption for f in serial.figures]
    assert forked.skipped == serial.skipped and forked.failed == serial.failed == []
    assert forked_files == serial_files  # every PNG, CSV and table byte for byte
    assert sorted(p.name for p in (tmp_path / "forked").glob("*.pdf")) == sorted(
        p.name for p in (tmp_path / "serial").glob("*.pdf"))


def test_a_bounded_set_of_per_problem_figures_is_previewed_as_png(tmp_path):
    synthetic_runs.write_runs(tmp_path / "runs", runs=12, problems=3)
    rep, files = _report(tmp_path, "r", max_problem_figures=1)
    out = tmp_path / "r"
    per_problem = [f for f in rep.figures if f.stem.startswith(bench.PER_PROBLEM_PREFIXES)]
    suite_level = [f for f in rep.figures if f not in per_problem]  # suite_ecdf, suite_cd, bias_*: never bounded
    assert suite_level and per_problem
    assert all([p.suffix for p in f.paths] == [".png", ".pdf"] for f in suite_level)
    assert all([p.suffix for p in f.paths] == [".png"] for f in per_problem)
    for f in rep.figures:
        assert all(p.is_file() for p in f.paths)
        assert (out / f"{f.stem}.pdf").is_file() == (f in suite_level)
    md = (out / "figures.md").read_text()
    assert "as PNG previews: --problems adds their PDFs" in md
    assert f"- **{per_problem[0].stem}** ([png]({per_problem[0].stem}.png)):" in md
    assert "- **suite_ecdf** ([png](suite_ecdf.png), [pdf](suite_ecdf.pdf)):" in md
    # naming a problem draws it in full
    named = rep.records.runs["problem"].iloc[0]
    rep2 = report.build([tmp_path / "runs"], tmp_path / "r2", n_boot=50, max_problem_figures=1,
                        figure_problems=[named])
    assert all([p.suffix for p in f.paths] == [".png", ".pdf"] for f in rep2.figures if "bsf" in f.stem)


def test_autorank_prints_nothing(tmp_path, capfd):
    synthetic_runs.write_runs(tmp_path / "runs", runs=20, problems=5)  # autorank needs 5 problems
    rep = report.build([tmp_path / "runs"], tmp_path / "r", n_boot=50, figure_problems=[])
    out = capfd.readouterr().out
    assert rep.suite is not None and any(r is not None for r, _ in rep.suite.cd.values())
    assert "meanrank" not in out and "Tests for normality" not in out and out == ""


def test_plain_log_labels_are_matplotlibs_without_mathtext():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_yscale("log")
    ax.set_ylim(1e-7, 30)
    fig.canvas.draw()
    before = [t.get_text() for t in ax.get_yticklabels()]
    style.plain_log_labels(ax.yaxis)
    fig.canvas.draw()
    after = [t.get_text() for t in ax.get_yticklabels()]
    plt.close(fig)
    assert all(b.startswith("$") for b in before if b) and not any("$" in a for a in after)
    assert "10⁻⁶" in after and "10¹" in after and len(before) == len(after)


def test_a_dead_worker_sends_the_figures_back_to_the_main_process(tmp_path):
    parent = os.getpid()

    def make(i):
        if os.getpid() != parent:  # a worker that dies mid-figure
            os._exit(3)
        return style.Written(stem=f"f{i}", paths=(), caption=f"figure {i}")

    queue = report.FigureQueue()
    queue.skip("first", "noted before any figure")
    for i in range(report.MIN_PARALLEL_FIGURES):
        queue.draw(f"f{i}", functools.partial(make, i))
    queue.fail("suite", "ValueError: noted between figures")
    queue.draw("last", functools.partial(make, 99))
    rep = report.Report(out_dir=tmp_path, records=None, summary=pd.DataFrame())
    queue.run(rep, jobs=2)
    assert [f.stem for f in rep.figures] == [f"f{i}" for i in range(report.MIN_PARALLEL_FIGURES)] + ["f99"]
    assert rep.skipped == [("first", "noted before any figure")]
    assert rep.failed == [("suite", "ValueError: noted between figures")]
