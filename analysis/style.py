"""One place for the look of every figure: method order, labels, colours, parameter labels, saving.

Figures never pick colours themselves; they ask :func:`palette` with the full runs frame, so one
method has one colour in every figure of a report (cocopp keeps its styles in one module too).
Every method has a colour and a line style; variants of a method (e.g. an eta0 ablation) share
both, shaded and marked by rank.
Problems (objective plus the ``objective.*`` keys that differ, :mod:`analysis.load`) are not
styled: each gets its own figures; :func:`problem_label` / :func:`stem_name` name them.
"""
from __future__ import annotations

import colorsys
import re
import zlib
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: the report runs on servers and in tests
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import seaborn as sns  # noqa: E402

# Known optimizer config names in the paper's order (Table II), with display labels and colours
# (Okabe–Ito, colour-blind safe).
METHOD_ORDER = ("cmaes", "gd", "guided_es", "surge_nodecay", "surge")
METHOD_LABELS = {
    "cmaes": "CMA-ES",
    "gd": "GD",
    "guided_es": "Guided ES",
    "surge_nodecay": "SurGE w/o decay",
    "surge": "SurGE",
}
METHOD_COLOURS = {
    "cmaes": "#0072B2",
    "gd": "#E69F00",
    "guided_es": "#009E73",
    "surge_nodecay": "#CC79A7",
    "surge": "#D55E00",
}
# Unknown methods get one of these, chosen by a stable hash of the name (not Python's hash()).
FALLBACK_COLOURS = ("#56B4E9", "#8C564B", "#17BECF", "#BCBD22", "#7F7F7F", "#000000", "#9467BD")
# Every method also has its own line style, so lines stay apart in grey print and for colour-blind
# readers; variants of a method keep its style and are told apart by shade and marker.
METHOD_LINESTYLES = {"cmaes": "-", "gd": (0, (5, 2)), "guided_es": (0, (3, 1, 1, 1)),
                     "surge_nodecay": (0, (1, 1)), "surge": (0, (8, 2, 2, 2))}
FALLBACK_LINESTYLES = ((0, (4, 1, 1, 1, 1, 1)), (0, (2, 2)), (0, (6, 1)), "-.")
VARIANT_MARKERS = ("", "o", "s", "^", "D", "v", "P")

BASELINE = "cmaes"

# Design parameters (MUPS names; synthetic objectives fall back to the raw name).
PARAM_LABELS = {"k_s": r"$k_s$", "l_0": r"$l_0$", "l_r": r"$l_r$", "l_c": r"$l_c$"}
PARAM_UNITS = {"k_s": "N/m", "l_0": "m", "l_r": "m", "l_c": "m"}

FIG_WIDTH = 6.4  # inches; one paper column is about 3.5, the figures are read on screen first


class SkipFigure(Exception):
    """A figure's inputs are absent; the report says so in figures.md instead of failing."""


@dataclass(frozen=True)
class Written:
    """A saved figure: its file stem, the files written and the caption line for figures.md."""

    stem: str
    paths: tuple[Path, ...]
    caption: str


def method_label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def run_label(method: str, variant: str = "") -> str:
    """Display label of a (method, variant): "SurGE" or "SurGE (eta0=0.3)"."""
    base = method_label(method)
    return f"{base} ({variant})" if variant else base


def problem_label(objective: str, problem_variant: str = "") -> str:
    """Display label of a problem: "rosenbrock" or "rosenbrock (surrogate.angle_deg=30)"."""
    return f"{objective} ({problem_variant})" if problem_variant else objective


def select_problem(frame, problem: str):
    """Rows of a tidy frame on one problem (by its ``problem`` column, else by ``objective``)."""
    column = "problem" if "problem" in frame else "objective"
    return frame[frame[column] == problem]


def problem_sort_key(objective: str, problem_variant: str = "") -> tuple:
    """Problems sort by objective, then the plain problem first, then numerically by their values."""
    return (objective, _variant_key(problem_variant))


def stem_name(text: str) -> str:
    """File-name part of a label: "rosenbrock (surrogate.angle_deg=30)" -> "rosenbrock_surrogate.angle_deg_30"."""
    out = re.sub(r"_+", "_", safe_name(text)).strip("_")
    return out or "_"


def method_rank(method: str) -> tuple[int, str]:
    """Sort key: the paper's order first, unknown methods after, alphabetically."""
    if method in METHOD_ORDER:
        return (METHOD_ORDER.index(method), "")
    return (len(METHOD_ORDER), method)


def sort_key(method: str, variant: str = "") -> tuple:
    return method_rank(method) + (_variant_key(variant),)


def _variant_key(variant: str) -> tuple:
    """Variants sort with "" first, then numerically where the values are numbers."""
    parts = []
    for item in variant.split(", ") if variant else []:
        value = item.split("=", 1)[-1]
        try:
            parts.append((0, float(value), ""))
        except ValueError:
            parts.append((1, 0.0, value))
    return (len(parts) > 0, tuple(parts))


def method_colour(method: str) -> str:
    if method in METHOD_COLOURS:
        return METHOD_COLOURS[method]
    return FALLBACK_COLOURS[zlib.crc32(method.encode()) % len(FALLBACK_COLOURS)]


def method_linestyle(method: str):
    if method in METHOD_LINESTYLES:
        return METHOD_LINESTYLES[method]
    return FALLBACK_LINESTYLES[zlib.crc32(method.encode()) % len(FALLBACK_LINESTYLES)]


def _shade(colour: str, rank: int) -> str:
    """Rank 0 keeps the colour; further ranks alternate lighter and darker."""
    if rank == 0:
        return colour
    h, l, s = colorsys.rgb_to_hls(*mcolors.to_rgb(colour))
    step = 0.16 * ((rank + 1) // 2)
    l = min(0.85, l + step) if rank % 2 else max(0.15, l - step)
    return mcolors.to_hex(colorsys.hls_to_rgb(h, l, s))


@dataclass(frozen=True)
class LineStyle:
    label: str
    colour: str
    linestyle: object  # a matplotlib line style: a name or an (offset, dashes) tuple
    marker: str = ""   # "" for a method's first variant, a marker for the others


def palette(runs) -> dict[str, LineStyle]:
    """Label -> style for every (method, variant) in the runs frame, in display order.

    Call it with the full runs frame of a report so that every figure agrees.
    """
    pairs = sorted({(m, v) for m, v in zip(runs["method"], runs["variant"])}, key=lambda p: sort_key(*p))
    out: dict[str, LineStyle] = {}
    rank_in_method: dict[str, int] = {}
    for method, variant in pairs:
        rank = rank_in_method.get(method, 0)
        rank_in_method[method] = rank + 1
        label = run_label(method, variant)
        out[label] = LineStyle(
            label=label,
            colour=_shade(method_colour(method), rank),
            linestyle=method_linestyle(method),
            marker=VARIANT_MARKERS[rank % len(VARIANT_MARKERS)],
        )
    return out


def param_label(name: str, unit: str | None = None) -> str:
    unit = unit if unit else PARAM_UNITS.get(name, "")
    text = PARAM_LABELS.get(name, name)
    return f"{text} [{unit}]" if unit else text


def apply_theme() -> None:
    sns.set_theme(context="paper", style="whitegrid", font_scale=1.1)
    plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 150, "pdf.fonttype": 42, "legend.frameon": False})


def new_figure(nrows: int = 1, ncols: int = 1, width: float = FIG_WIDTH, height: float | None = None, **kw):
    apply_theme()
    height = height if height is not None else 0.62 * width
    return plt.subplots(nrows, ncols, figsize=(width, height), layout="constrained", squeeze=False, **kw)


def safe_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in str(text))


def save(fig, out_dir: Path, stem: str, caption: str) -> Written:
    """Write PNG and PDF, close the figure, return the record for figures.md."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = tuple(out_dir / f"{stem}.{ext}" for ext in ("png", "pdf"))
    for path in paths:
        fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return Written(stem=stem, paths=paths, caption=caption)


def legend_above(fig, axes, ncol: int | None = None, title: str | None = None) -> None:
    """One legend for the figure, outside the axes at the top, from the axes' handles."""
    handles, labels = [], []
    for ax in list(axes):
        for h, l in zip(*ax.get_legend_handles_labels()):
            if l not in labels and not l.startswith("_"):
                handles.append(h)
                labels.append(l)
    if handles:
        fig.legend(handles, labels, loc="outside upper center", ncol=ncol or min(len(labels), 4), title=title,
                   title_fontsize="medium")
