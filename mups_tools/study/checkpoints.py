"""How a training run's policy changes over its checkpoints: one policy report per checkpoint.

    surge-bench-study checkpoints RUN_DIR [--out FILE.md] [policy_report overrides ...]

For every co-design checkpoint ``RUN_DIR/checkpoints/policy_<it>.pt`` that
``python -m mups_tools.train_policy`` wrote (and ``policy_warm_start.pt`` as iteration −1), runs
``python -m mups_tools.policy_report objective/policy=learned objective.policy.checkpoint=<it>`` into
``RUN_DIR/checkpoint_reports/<it>/`` (kept: a rerun only reports new checkpoints), then writes one
row per checkpoint — survival, apex, touchdowns, the smaller stance/flight leakage, Spearman ρ,
the surrogate's height signal, roughness, and (reports since the apex budget) the median flight time,
lift-off height and the share of flights longer than the clock allows — to ``RUN_DIR/checkpoint_table.csv`` and a Markdown table
(``--out``, default ``RUN_DIR/checkpoint_table.md``). Default overrides make one report ≈ 12 s:
``random_designs=128 slice_grid=8 gradquality_grid=8`` (later overrides win). The reports are the
measurements themselves (mups_tools/policy_report.py); this script only loops and tabulates.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import pandas as pd
from hydra import compose, initialize_config_module
from hydra.errors import HydraException

from mups_tools.policy_report import policy_report as run_report
from mups_tools.study import REFERENCE
from objectives.space import ConfigError
from surge_bench.resources import simulator_threads

QUICK = ["random_designs=128", "slice_grid=8", "gradquality_grid=8"]


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """(iteration, file) of the run's co-design checkpoints, the warm start as −1, in order."""
    found = [(int(m.group(1)), p) for p in (run / "checkpoints").glob("policy_*.pt")
             if (m := re.fullmatch(r"policy_(\d+)\.pt", p.name))]
    if (run / "policy_warm_start.pt").is_file():
        found.append((-1, run / "policy_warm_start.pt"))
    return sorted(found)


def policy_report(checkpoint: str, out: Path, overrides: list[str]) -> dict | int:
    """``out/report.json`` of one policy report (a learned checkpoint, or ``reference``), run in this
    process (conf/policy_report.yaml with ``overrides``) unless it is there already; exit code 2 (one
    line printed) when its config is bad."""
    if not (out / "report.json").is_file():
        policy = ([f"objective/policy={REFERENCE}"] if checkpoint == REFERENCE
                  else ["objective/policy=learned", f"objective.policy.checkpoint={checkpoint}"])
        try:
            with initialize_config_module("surge_bench.conf", version_base="1.3"):  # the report composes gradquality
                cfg = compose("policy_report", overrides=[*policy, *overrides])
                if cfg.objective.threads is None:  # as the command line (surge_bench.cli.run_tool)
                    cfg.objective.threads = simulator_threads(1)
                out.mkdir(parents=True, exist_ok=True)
                run_report(cfg, out)
        except (ConfigError, HydraException) as exc:
            print(f"surge-bench-study: policy report of {checkpoint}: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
    return json.loads((out / "report.json").read_text())


def markdown(df: pd.DataFrame) -> str:
    """A data frame as a Markdown table (floats to 3 decimals)."""
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _num(v) -> float:
    return float("nan") if v is None else float(v)  # report.json writes NaN as null


def row(it: int, report: dict) -> dict:
    """The table row of one policy report."""
    h, leak, rho = report["hopping"], report["leakage"], report["spring_correlation"]
    sh = report.get("surrogate_height", {})
    least = lambda key: min((x for v in leak.values() if (x := _num(v[key])) == x), default=float("nan"))
    return {"iteration": it, "survival_4d": _num(report["survival"]["random_4d"]), "apex_m": _num(h["apex_median"]),
            "touchdowns": _num(h["touchdowns_median"]), "leakage_vz_min": least("vz"),
            "leakage_knee_min": least("knee_speed"), "rho_stance": _num(rho["stance_time"]["rho"]),
            "rho_apex": _num(rho["apex"]["rho"]), "norm_ratio_height": _num(sh.get("norm_ratio_height")),
            "cos_height": _num(sh.get("cos_height")), "roughness": _num(report["roughness"]["fraction"]),
            "flight_s": _num(h.get("flight_time_median")), "liftoff_m": _num(h.get("liftoff_height_median")),
            "flights_over_tick_limit": _num(report.get("apex_budget", {}).get("flights_over_tick_limit"))}


def main(argv=None) -> int:
    """Report every checkpoint of a training run and tabulate (module doc)."""
    ap = argparse.ArgumentParser(prog="surge-bench-study checkpoints", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a train_policy run directory (with checkpoints/policy_<it>.pt)")
    ap.add_argument("--out", type=Path, default=None, help="Markdown table (default RUN/checkpoint_table.md)")
    args, overrides = ap.parse_known_args(argv)
    found = checkpoints(args.run)
    if not found:
        print(f"surge-bench-study checkpoints: no checkpoints/policy_<it>.pt in {args.run} (train with "
              f"`python -m mups_tools.train_policy`)", file=sys.stderr)
        return 2
    rows = []
    for it, path in found:
        report = policy_report(str(path.resolve()), args.run / "checkpoint_reports" / str(it), [*QUICK, *overrides])
        if isinstance(report, int):
            return report
        rows.append(row(it, report))
        print(" ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in rows[-1].items()))
    df = pd.DataFrame(rows)
    df.to_csv(args.run / "checkpoint_table.csv", index=False)
    md = args.out or args.run / "checkpoint_table.md"
    md.write_text(markdown(df))
    print(f"-> {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
