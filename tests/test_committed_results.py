"""Committed results come from committed code: writing into docs/results/ is refused (one line, exit 2)
when the checkout or a record it reads carries a ``-dirty`` git commit, unless explicitly allowed."""
import json

from analysis.__main__ import main as analysis_main
from analysis.__main__ import recorded_commits
from surge_bench.committed_results import RESULTS_DIR, dirty_results_refusal

CLEAN, DIRTY = "a" * 40, "b" * 40 + "-dirty"


def test_refusal_names_the_dirty_commit_and_the_switch(tmp_path):
    out = tmp_path / "results" / "paper_table"
    here = dict(results_dir=tmp_path / "results")
    msg = dirty_results_refusal(out, [CLEAN, DIRTY], current=CLEAN, **here)
    assert msg and "bbbbbbbbbbbb-dirty" in msg and "--allow-dirty" in msg and "\n" not in msg
    msg = dirty_results_refusal(out, [CLEAN], current=DIRTY, **here)
    assert msg and "this checkout" in msg
    assert dirty_results_refusal(out, [CLEAN], current=CLEAN, **here) is None
    assert dirty_results_refusal(out, [DIRTY], allow_dirty=True, current=DIRTY, **here) is None
    assert dirty_results_refusal(tmp_path / "report", [DIRTY], current=DIRTY, **here) is None  # not docs/results
    assert dirty_results_refusal(out, [None], current=None, **here) is None  # outside a git checkout: nothing known


def test_analysis_refuses_to_write_dirty_runs_into_docs_results(tmp_path, capsys):
    run = tmp_path / "sweep" / "0_cmaes_sphere_s0"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"status": "complete", "git_commit": DIRTY}))
    (run / "robustness.json").write_text(json.dumps({"k32": {"git_commit": CLEAN}}))
    assert recorded_commits([tmp_path / "sweep"]) == {DIRTY, CLEAN}
    out = RESULTS_DIR / "_never_written_by_a_test"
    assert analysis_main([str(tmp_path / "sweep"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("analysis: --out ") and "-dirty" in err and "--allow-dirty" in err and "\n" not in err
    assert not out.exists()


def test_policy_report_callback_follows_the_checkout(capsys):
    from omegaconf import OmegaConf

    from surge_bench.committed_results import CommittedResultsGuard
    from surge_bench.provenance import git_commit

    def start(run_dir, allow):
        cfg = OmegaConf.create({"hydra": {"run": {"dir": str(run_dir)}}, "allow_dirty": allow})
        try:
            CommittedResultsGuard().on_run_start(cfg)
        except SystemExit as exc:
            return exc.code
        return 0

    inside = RESULTS_DIR / "_never_written_by_a_test"
    assert start(RESULTS_DIR.parent.parent / "outputs" / "policy_report" / "x", False) == 0
    assert start(inside, True) == 0
    dirty = str(git_commit()).endswith("-dirty")
    assert start(inside, False) == (2 if dirty else 0)  # refused exactly when this checkout is dirty
    if dirty:
        assert "allow_dirty=true" in capsys.readouterr().err
    assert not inside.exists()
