"""python -m analysis.export: BBOB runs read back by the real cocopp (offline) and every run by the real
iohinspector, with evaluation counts, runtimes and best-so-far equal to the run records."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg, run_cli
from test_robustness import save_config

from analysis import export
from surge_bench.run import run

BBOB = [(opt, fn, inst) for opt in ("cmaes", "random_search") for fn in (1, 7) for inst in (1, 2)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """8 small BBOB runs (2 methods x f1, f7 x instances 1, 2; 2-D, 4 x 6 evaluations), SurGE / GD on a
    sphere (a surrogate rollout before each generation's candidates) and one 4-D BBOB run (not COCO's)."""
    root = tmp_path_factory.mktemp("export_runs")
    jobs = [([f"optimizer={o}", "objective=bbob", f"objective.function={f}", f"objective.instance={i}",
              "objective.dim=2", "optimizer.popsize=6", "generations=4"], f"{o}_f{f}_i{i}") for o, f, i in BBOB]
    jobs += [([f"optimizer={o}", "objective=sphere", "generations=3"], f"{o}_sphere") for o in ("surge", "gd")]
    jobs.append((["optimizer=cmaes", "objective=bbob", "optimizer.popsize=6", "generations=4"], "bbob_4d"))  # 4-D
    for overrides, name in jobs:
        cfg = compose_cfg([*overrides, "seed=0"])
        run(cfg, root / name)
        save_config(cfg, root / name)
    return root


def records(run_dir: Path) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    return (json.loads((run_dir / "summary.json").read_text()), pd.read_csv(run_dir / "generations.csv"),
            pd.read_csv(run_dir / "population.csv"))


def test_evaluation_index_puts_other_evaluations_before_the_candidates():
    gens = pd.DataFrame({"generation": [0, 1], "evaluations": [17, 34]})  # 1 rollout + 16 candidates each
    pop = pd.DataFrame({"generation": [0] * 16 + [1] * 16, "index": list(range(16)) * 2})
    np.testing.assert_array_equal(export.evaluation_index(gens, pop), np.r_[2:18, 19:35])
    with pytest.raises(export.ExportError, match="generation 0 has more candidates"):
        export.evaluation_index(pd.DataFrame({"generation": [0], "evaluations": [3]}), pop[:4])


COCOPP = textwrap.dedent("""
    import glob, json, sys, warnings
    warnings.simplefilter("ignore")
    import cocopp
    cocopp.genericsettings.interactive_mode = False
    out, folders, targets = sys.argv[1], sys.argv[2:-1], json.loads(sys.argv[-1])
    sets = []
    for info in sorted(glob.glob(folders[0] + "/../*/*.info")):
        for ds in cocopp.load(info):
            sets.append({"alg": ds.algId, "f": ds.funcId, "dim": ds.dim, "instances": ds.instancenumbers,
                         "maxevals": ds.maxevals.tolist(), "final": ds.finalfunvals.tolist(),
                         "at": [list(map(float, e)) for e in ds.detEvals(targets)]})
    cocopp.main(["-o", out, "--no-svg", "--tab-only", *folders])
    print(json.dumps(sets))
""")


def test_coco_export_is_read_by_cocopp_offline_with_the_records_runtimes(runs, tmp_path):
    out = tmp_path / "coco"
    res = run_cli(["coco", str(runs), "--out", str(out)], tmp_path, module="analysis.export", in_process=True)
    assert res.returncode == 0, res.stderr
    assert "sphere is not BBOB" in res.stdout  # the sphere runs are not exported, nor the 4-D one
    assert "dimension 4 is not one of COCO's BBOB dimensions" in res.stdout
    info = (out / "CMA-ES" / "bbobexp_f7.info").read_text().splitlines()
    assert info[0].startswith("suite = 'bbob', funcId = 7, DIM = 2, Precision = 1.000e-08, algId = 'CMA-ES'")
    assert info[2].startswith("data_f7/bbobexp_f7_DIM2.dat, 1:24|") and ", 2:24|" in info[2]
    targets = [10.0, 1.0, 0.1, 1e-2]
    # no network: every URL cocopp tries goes to a closed local port, its cache into the test's folder
    env = dict(os.environ, http_proxy="http://127.0.0.1:9", https_proxy="http://127.0.0.1:9", no_proxy="",
               XDG_CACHE_HOME=str(tmp_path / "cache"), MPLBACKEND="agg")
    pp = subprocess.run([sys.executable, "-c", COCOPP, str(tmp_path / "pp"), str(out / "CMA-ES"),
                         str(out / "Random_search"), json.dumps(targets)], cwd=tmp_path, capture_output=True,
                        text=True, timeout=300, env=env)
    assert pp.returncode == 0, pp.stderr[-3000:]
    assert (tmp_path / "pp" / "index.html").is_file() and list((tmp_path / "pp").glob("*/pptables.html"))
    sets = json.loads(pp.stdout.strip().splitlines()[-1])
    assert {(s["alg"], s["f"], s["dim"]) for s in sets} == {
        (a, f, 2) for a in ("CMA-ES", "Random search") for f in (1, 7)}
    got = sorted((s["alg"], s["f"], inst, s["maxevals"][k], s["final"][k], tuple(at[k] for at in s["at"]))
                 for s in sets for k, inst in enumerate(s["instances"]))
    want = []
    for opt, fn, inst in BBOB:
        summary, gens, pop = records(runs / f"{opt}_f{fn}_i{inst}")
        best = np.minimum.accumulate(pop["fitness"].to_numpy())
        first = tuple(float(np.argmax(best <= t) + 1) if (best <= t).any() else float("nan") for t in targets)
        alg = "CMA-ES" if opt == "cmaes" else "Random search"  # the display label; its folder Random_search
        want.append((alg, fn, inst, summary["evaluations"], summary["final_bsf"], first))
    assert len(got) == len(want) == 8
    for g, w in zip(got, sorted(want)):
        assert g[:4] == w[:4] and g[4] == pytest.approx(w[4], rel=1e-15)
        np.testing.assert_array_equal(g[5], w[5])  # cocopp's runtimes: the records' exact evaluation


def test_ioh_export_is_read_back_by_iohinspector_with_the_records_counts_and_bsf(runs, tmp_path):
    import iohinspector
    import polars as pl

    out = tmp_path / "ioh"
    res = run_cli(["ioh", str(runs), "--out", str(out)], tmp_path, module="analysis.export", in_process=True)
    assert res.returncode == 0, res.stderr
    assert "11 runs" in res.stdout
    dm = iohinspector.DataManager()
    dm.add_folder(str(out))
    overview = dm.overview
    assert len(overview) == 11
    assert set(overview["function_id"]) == {1, 7, 1001} and set(overview["suite"]) == {"BBOB", "surge-bench"}
    # which record each IOH run is: the JSON's run order (the scenario's runs are its run_ids 1, 2, ...)
    record_of = {}
    for path in out.glob("*/*.json"):
        doc = json.loads(path.read_text())
        for scen in doc["scenarios"]:
            for run_id, entry in enumerate(scen["runs"], 1):
                record_of[(doc["algorithm"]["name"], doc["function_id"], scen["dimension"], run_id)] = entry["record"]
    raw = dm.load(monotonic=False)
    mono = dm.load(monotonic=True)
    for row in overview.iter_rows(named=True):
        run_dir = Path(record_of[(row["algorithm_name"], row["function_id"], row["dimension"], row["run_id"])])
        summary, gens, pop = records(run_dir)
        assert row["evals"] == summary["evaluations"] == gens["evaluations"].iloc[-1]
        assert row["best_y"] == summary["final_bsf"]
        mine = raw.filter(pl.col("data_id") == row["data_id"]).sort("evaluations")
        y = mine["raw_y"].to_numpy()
        if run_dir.name.startswith("surge"):  # a rollout at the mean before each generation's 16 candidates
            assert mine["evaluations"][0] == 1 and y[0] == np.inf
            mine, y = mine[1:], y[1:]
        np.testing.assert_array_equal(y, pop["fitness"].to_numpy())
        np.testing.assert_array_equal(mine["evaluations"].to_numpy(),
                                      export.evaluation_index(gens, pop.sort_values(["generation", "index"])))
        # best-so-far at each generation's last evaluation: generations.csv's bsf
        best = mono.filter(pl.col("data_id") == row["data_id"])
        at = [best.filter(pl.col("evaluations") <= e)["raw_y"].min() for e in gens["evaluations"]]
        np.testing.assert_array_equal(at, gens["bsf"].to_numpy())


def test_bad_input_is_one_line_and_exit_2(runs, tmp_path):
    for args, needle in (
            (["coco", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x")], "not a folder"),
            (["coco", str(runs / "surge_sphere"), "--out", str(tmp_path / "y")], "no complete BBOB runs"),
            (["coco", str(runs / "bbob_4d"), "--out", str(tmp_path / "w")], "no complete BBOB runs"),
            (["ioh", str(runs), "--out", str(runs / "gd_sphere")], "is not empty"),
            (["ioh", str(runs), "--out", str(runs / "gd_sphere" / "summary.json")], "is a file")):
        res = run_cli(args, tmp_path, module="analysis.export", in_process=True)
        assert res.returncode == 2, (args, res.stdout, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in res.stderr, res.stderr
    res = run_cli(["--help"], tmp_path, module="analysis.export", in_process=True)
    assert res.returncode == 0 and "cocopp" in res.stdout and "iohinspector" in res.stdout
    res = run_cli(["xml", str(runs), "--out", str(tmp_path / "z")], tmp_path, module="analysis.export",
                  in_process=True)
    assert res.returncode == 2 and "invalid choice: 'xml'" in res.stderr
