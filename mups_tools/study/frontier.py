"""Every checkpoint of training runs on two of the learned-policy issue's bars: where the frontier lies.

    surge-bench-study frontier LABEL=RUN_DIR [LABEL=RUN_DIR ...] [--x apex_m] [--y norm_ratio_height]
                                   [--figure FILE.png]

Reads the policy reports that ``surge-bench-study checkpoints RUN_DIR`` wrote
(``RUN_DIR/checkpoint_reports/<iteration>/report.json``), takes every bar's measurement of each
(:func:`mups_tools.policy_bars.measured`) and prints how many checkpoints meet the ``--x`` bar, the
``--y`` bar, both, both with every other bar, and every bar. ``--figure`` draws them in the (x, y) plane with
the two bars' allowed region shaded, a filled marker where a checkpoint meets every *other* bar and a hollow
one where it does not (PNG and PDF; the table of every checkpoint as CSV beside them). One label may name
several run directories (a seed rerun with a denser ``checkpoint_every``: training is deterministic), each
iteration counted once. Only reads and draws:
the measurements are the reports', the bars ``policy_bars``'.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pandas as pd

from mups_tools.policy_bars import BAR, BARS, measured


def checkpoints(label: str, run: Path) -> list[dict]:
    """One row per reported checkpoint of a run: its measurements and which bars it meets."""
    rows = []
    for f in (run / "checkpoint_reports").glob("*/report.json"):
        values = measured(json.loads(f.read_text()))
        rows.append({"run": label, "iteration": int(f.parent.name), **values,
                     **{f"met_{b.name}": b.met(values[b.name]) for b in BARS}})
    return sorted(rows, key=lambda r: r["iteration"])


def counts(df: pd.DataFrame, x: str, y: str) -> dict:
    """How many checkpoints meet x, y, both, both with every other bar, and every bar."""
    bars = [b.name for b in BARS if b.kind == "bar"]
    others = [n for n in bars if n not in (x, y)]
    both = df[f"met_{x}"] & df[f"met_{y}"]
    rest = df[[f"met_{n}" for n in others]].all(axis=1)
    return {"checkpoints": len(df), x: int(df[f"met_{x}"].sum()), y: int(df[f"met_{y}"].sum()),
            "both": int(both.sum()), "both_and_every_other_bar": int((both & rest).sum()),
            "every_bar": int(df[[f"met_{n}" for n in bars]].all(axis=1).sum())}


def draw(df: pd.DataFrame, x: str, y: str, path: Path) -> None:
    """The checkpoints in the (x, y) plane, the bars' region shaded (module doc)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    others = [b.name for b in BARS if b.kind == "bar" and b.name not in (x, y)]
    rest = df[[f"met_{n}" for n in others]].all(axis=1)
    fig, ax = plt.subplots(figsize=(8.6, 5.2))
    runs = list(dict.fromkeys(df["run"]))
    cmap = plt.get_cmap("tab10" if len(runs) <= 10 else "tab20")
    bx, by = BAR[x], BAR[y]
    fin = lambda *v: [u for u in v if math.isfinite(u)]
    xs, ys = df[x].dropna(), df[y].dropna()
    xlim = (min(fin(xs.min(), bx.lo)) - 0.01, max(fin(xs.max(), bx.hi)) + 0.01)
    ylim = (min(fin(0.0, ys.min())), 1.1 * max(fin(ys.max(), by.lo)))
    ax.axvspan(max(bx.lo, xlim[0]), min(bx.hi, xlim[1]), ymin=0, ymax=1, color="0.92", zorder=0)
    ax.fill_between([max(bx.lo, xlim[0]), min(bx.hi, xlim[1])], max(by.lo, ylim[0]), min(by.hi, ylim[1]),
                    color="tab:green", alpha=0.15, zorder=0, label=f"{x} {bx.text} and {y} {by.text}")
    for k, (label, g) in enumerate(df.groupby("run", sort=False)):
        color = cmap(k % cmap.N)
        g = g.sort_values("iteration")
        ax.plot(g[x], g[y], "-", color=color, lw=0.6, alpha=0.5)
        met = rest[g.index]
        ax.scatter(g[x][met], g[y][met], color=color, s=28, zorder=3, label=f"{label}")
        ax.scatter(g[x][~met], g[y][~met], facecolors="none", edgecolors=color, s=28, zorder=3)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(f"{x} (bar {bx.text})")
    ax.set_ylabel(f"{y} (bar {by.text})")
    ax.set_title("every checkpoint: filled = meets every other bar, hollow = misses one", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)


def main(argv=None) -> int:
    """Read, count and draw (module doc)."""
    ap = argparse.ArgumentParser(prog="surge-bench-study frontier", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="LABEL=RUN_DIR (a train_policy run reported by surge-bench-study checkpoints)")
    ap.add_argument("--x", default="apex_m", help="the bar on the x axis (default apex_m)")
    ap.add_argument("--y", default="norm_ratio_height", help="the bar on the y axis (default norm_ratio_height)")
    ap.add_argument("--figure", type=Path, default=None, help="PNG to draw (PDF and CSV beside it)")
    args = ap.parse_args(argv)
    names = [b.name for b in BARS if b.kind == "bar"]
    for axis in ("x", "y"):
        if getattr(args, axis) not in names:
            print(f"surge-bench-study frontier: --{axis}: unknown bar {getattr(args, axis)!r}; allowed: {', '.join(names)}",
                  file=sys.stderr)
            return 2
    rows = []
    for spec in args.runs:
        label, sep, run = spec.partition("=")
        found = checkpoints(label, Path(run)) if sep and label else []
        if not found:
            print(f"surge-bench-study frontier: runs: {spec!r} is not LABEL=RUN_DIR with checkpoint_reports/<it>/report.json "
                  f"(run surge-bench-study checkpoints RUN_DIR first)", file=sys.stderr)
            return 2
        rows += found
    df = pd.DataFrame(rows).drop_duplicates(["run", "iteration"]).reset_index(drop=True)
    print(" ".join(f"{k} {v}" for k, v in counts(df, args.x, args.y).items()))
    for label, g in df.groupby("run", sort=False):
        print(f"{label}: " + " ".join(f"{k} {v}" for k, v in counts(g, args.x, args.y).items()))
    if args.figure:
        draw(df, args.x, args.y, args.figure)
        df.to_csv(args.figure.with_suffix(".csv"), index=False)
        print(f"-> {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
