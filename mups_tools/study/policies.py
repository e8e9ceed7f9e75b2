"""Policies side by side against the learned-policy issue's bars: one full policy report each.

    surge-bench-study policies LABEL=CHECKPOINT.pt [LABEL=reference ...] --reports DIR
                                   [--out FILE.md] [policy_report overrides ...]

For every ``LABEL=CHECKPOINT`` (a co-design checkpoint of ``python -m mups_tools.train_policy``, or
``reference`` for the analytic controller) runs ``python -m mups_tools.policy_report`` at its full
settings (256 random designs, 16² survival and gradquality slices, 48 Latin-hypercube designs, the 32²
roughness slice; later overrides win) into ``DIR/<n>/`` (kept: a rerun only reports what is missing),
then writes one row per policy — the checkpoint table's columns and the bars met
(:mod:`mups_tools.policy_bars`) — and, over the learned policies, the mean, std, min and max of every
column: how far a recipe's numbers move with its training seed. Markdown to ``--out`` (default
``DIR/policy_table.md``), CSV beside it. Only loops and tabulates: the measurements are the reports'.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from mups_tools.policy_bars import check
from mups_tools.study import REFERENCE
from mups_tools.study.checkpoints import markdown, policy_report, row


def table(items: list[tuple[str, str]], reports: Path, overrides: list[str]) -> pd.DataFrame | int:
    """One row per policy (module doc); a report's exit code when it fails."""
    rows = []
    for n, (label, checkpoint) in enumerate(items):
        ckpt = checkpoint if checkpoint == REFERENCE else str(Path(checkpoint).resolve())
        report = policy_report(ckpt, reports / str(n), overrides)
        if isinstance(report, int):
            return report
        r = {"policy": label, **{k: v for k, v in row(0, report).items() if k != "iteration"}}
        bars = [b for b in check(report) if b["kind"] == "bar"]
        r["bars_met"] = f"{sum(b['met'] for b in bars)}/{len(bars)}"
        r["bars_not_met"] = ", ".join(b["name"] for b in bars if not b["met"]) or "–"
        rows.append(r)
        print(" ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
    return pd.DataFrame(rows)


def spread(df: pd.DataFrame, learned: list[bool]) -> pd.DataFrame:
    """Mean, std (ddof 1), min and max of every numeric column over the learned policies."""
    num = df[learned].select_dtypes("number")
    stats = pd.DataFrame({"mean": num.mean(), "std": num.std(), "min": num.min(), "max": num.max()}).T
    return stats.reset_index(names="policy")


def main(argv=None) -> int:
    """Report every policy and tabulate (module doc)."""
    ap = argparse.ArgumentParser(prog="surge-bench-study policies", description=__doc__.split("\n\n")[0])
    ap.add_argument("policies", nargs="+", help="LABEL=CHECKPOINT.pt or LABEL=reference")
    ap.add_argument("--reports", type=Path, required=True, help="folder for the policy reports (kept between runs)")
    ap.add_argument("--out", type=Path, default=None, help="Markdown table (default REPORTS/policy_table.md)")
    args, overrides = ap.parse_known_args(argv)
    items = []
    for spec in args.policies:
        label, sep, checkpoint = spec.partition("=")
        if not sep or not label or not checkpoint:
            print(f"surge-bench-study policies: policies: expected LABEL=CHECKPOINT.pt or LABEL=reference, got {spec!r}",
                  file=sys.stderr)
            return 2
        if checkpoint != REFERENCE and not Path(checkpoint).is_file():
            print(f"surge-bench-study policies: policies: no checkpoint file {checkpoint!r} (LABEL=CHECKPOINT.pt or LABEL=reference)",
                  file=sys.stderr)
            return 2
        items.append((label, checkpoint))
    df = table(items, args.reports, overrides)
    if isinstance(df, int):
        return df
    learned = [c != REFERENCE for _, c in items]
    md = args.out or args.reports / "policy_table.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(md.with_suffix(".csv"), index=False)
    text = markdown(df)
    if sum(learned) > 1:
        text += "\nOver the learned policies:\n\n" + markdown(spread(df, learned))
    md.write_text(text)
    print(f"-> {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
