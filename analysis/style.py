"""One place for the look of every figure: colours, line styles, themes, saving.

Labels, method order and parameter names are :mod:`analysis.naming`'s (re-exported here); a
method's label, colour and order come from its optimizer YAML's ``display`` block, carried into
summary.json. Figures never pick colours themselves; they ask :func:`palette` with the full runs
frame, so one method has one colour in every figure of a report and no two methods share one
(cocopp keeps its styles in one module too).
Variants of a method (e.g. an eta0 ablation) share the method's hue, shaded and dashed by rank.
Problems (objective plus the ``objective.*`` keys that differ, :mod:`analysis.load`) are not
styled: each gets its own figures; :func:`problem_label` / :func:`stem_name` name them.
"""
from __future__ import annotations

import colorsys
import contextlib
import re
import zlib
from dataclasses import dataclass
from pathlib import Path

import matplotlib

from analysis.naming import (  # noqa: F401
    BASELINE,
    DEFAULT_BASELINE,
    PARAM_LABELS,
    PARAM_UNITS,
    display,
    method_label,
    method_rank,
    param_label,
    problem_label,
    problem_sort_key,
    run_label,
    sort_key,
)

matplotlib.use("Agg")  # headless: the report runs on servers and in tests
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker as mticker  # noqa: E402
import seaborn as sns  # noqa: E402

# Fallbacks only: a method's label, colour and order come from its optimizer YAML's ``display``
# block (analysis.naming). A method without a colour gets the first of these (Okabe–Ito, then
# tab10, colour-blind-safe first) that no other method of the report uses, starting at a stable
# hash of its name (not Python's hash()).
FALLBACK_COLOURS = ("#56B4E9", "#8C564B", "#17BECF", "#BCBD22", "#7F7F7F", "#000000", "#9467BD",
                    "#F0E442", "#1F77B4", "#FF7F0E", "#2CA02C", "#D62728", "#E377C2")
# Every method also has its own line style, so lines stay apart in grey print and for colour-blind
# readers (the paper's methods fixed, others by display order); variants of a method keep its style
# and are told apart by shade and marker.
METHOD_LINESTYLES = {"cmaes": "-", "gd": (0, (5, 2)), "guided_es": (0, (3, 1, 1, 1)),
                     "surge_nodecay": (0, (1, 1)), "surge": (0, (8, 2, 2, 2)),
                     "random_search": ":"}  # the floor: black and dotted
FALLBACK_LINESTYLES = ((0, (4, 1, 1, 1, 1, 1)), (0, (2, 2)), (0, (6, 1)), "-.", (0, (3, 3)), (0, (1, 2, 5, 2)))
VARIANT_MARKERS = ("", "o", "s", "^", "D", "v", "P")

FIG_WIDTH = 6.4  # inches; one paper column is about 3.5, the figures are read on screen first


class SkipFigure(Exception):
    """A figure's inputs are absent; the report says so in figures.md instead of failing."""


@dataclass(frozen=True)
class Written:
    """A saved figure: its file stem, the files written and the caption line for figures.md."""

    stem: str
    paths: tuple[Path, ...]
    caption: str








def select_problem(frame, problem: str):
    """Rows of a tidy frame on one problem (by its ``problem`` column, else by ``objective``)."""
    column = "problem" if "problem" in frame else "objective"
    return frame[frame[column] == problem]




def stem_name(text: str) -> str:
    """File-name part of a label: "rosenbrock (surrogate.angle_deg=30)" -> "rosenbrock_surrogate.angle_deg_30"."""
    out = re.sub(r"_+", "_", safe_name(text)).strip("_")
    return out or "_"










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


def method_linestyles(methods) -> dict[str, object]:
    """Method -> line style, no two methods alike while styles last: the paper's methods keep theirs,
    the others take the unused fallbacks in display order."""
    methods = sorted(set(methods), key=method_rank)
    out = {m: METHOD_LINESTYLES[m] for m in methods if m in METHOD_LINESTYLES}
    free = [ls for ls in FALLBACK_LINESTYLES if ls not in out.values()]
    for i, m in enumerate(m for m in methods if m not in out):
        out[m] = free[i % len(free)]
    return out


def method_linestyle(method: str):
    """The line style ``method`` gets when it is the only method of a report."""
    return method_linestyles([method])[method]


def method_colours(methods) -> dict[str, str]:
    """Method -> colour, no two methods alike: display colours first (in display order; a colour
    already taken by an earlier method is not reused), then a free fallback for each of the rest,
    probing :data:`FALLBACK_COLOURS` from a stable hash of the name (and evenly spaced HUSL hues
    once those run out)."""
    methods = sorted(set(methods), key=method_rank)
    out: dict[str, str] = {}
    taken: set[str] = set()
    for method in methods:
        colour = display(method).colour
        if colour is not None and mcolors.to_hex(colour) not in taken:
            out[method] = colour
            taken.add(mcolors.to_hex(colour))
    rest = [m for m in methods if m not in out]
    extra = [mcolors.to_hex(c) for c in sns.husl_palette(max(1, len(rest)))]
    for method in rest:
        start = zlib.crc32(method.encode()) % len(FALLBACK_COLOURS)
        probe = FALLBACK_COLOURS[start:] + FALLBACK_COLOURS[:start] + tuple(extra)
        colour = next((c for c in probe if mcolors.to_hex(c) not in taken),
                      extra[len(taken) % len(extra)])
        out[method] = colour
        taken.add(mcolors.to_hex(colour))
    return out


def method_colour(method: str) -> str:
    """The colour ``method`` gets when it is the only method of a report."""
    return method_colours([method])[method]


def palette(runs) -> dict[str, LineStyle]:
    """Label -> style for every (method, variant) in the runs frame, in display order.

    Call it with the full runs frame of a report so that every figure agrees.
    """
    pairs = sorted({(m, v) for m, v in zip(runs["method"], runs["variant"])}, key=lambda p: sort_key(*p))
    colours = method_colours(m for m, _ in pairs)
    styles = method_linestyles(m for m, _ in pairs)
    out: dict[str, LineStyle] = {}
    rank_in_method: dict[str, int] = {}
    for method, variant in pairs:
        rank = rank_in_method.get(method, 0)
        rank_in_method[method] = rank + 1
        label = run_label(method, variant)
        out[label] = LineStyle(
            label=label,
            colour=_shade(colours[method], rank),
            linestyle=styles[method],
            marker=VARIANT_MARKERS[rank % len(VARIANT_MARKERS)],
        )
    return out


def apply_theme() -> None:
    """Set the seaborn/matplotlib theme every figure of the report uses."""
    sns.set_theme(context="paper", style="whitegrid", font_scale=1.1)
    plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 150, "pdf.fonttype": 42, "legend.frameon": False})


def new_figure(nrows: int = 1, ncols: int = 1, width: float = FIG_WIDTH, height: float | None = None, **kw):
    """New themed figure and axes grid (``plt.subplots``, constrained layout, squeeze=False)."""
    apply_theme()
    height = height if height is not None else 0.62 * width
    return plt.subplots(nrows, ncols, figsize=(width, height), layout="constrained", squeeze=False, **kw)


def safe_name(text: str) -> str:
    """Text made safe for a file name: characters other than alphanumerics and ``._-`` become ``_``."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in str(text))


FORMATS = ("png", "pdf")  # what :func:`save` writes unless :func:`formats` says otherwise
_formats = list(FORMATS)


@contextlib.contextmanager
def formats(exts):
    """Inside the block :func:`save` writes only ``exts`` (e.g. ``("png",)``: a preview)."""
    before = list(_formats)
    _formats[:] = list(exts)
    try:
        yield
    finally:
        _formats[:] = before


def save(fig, out_dir: Path, stem: str, caption: str) -> Written:
    """Write PNG and PDF (the :func:`formats` in force), close the figure, return the record for
    figures.md.

    The layout engine runs once and both files share its result and one tight bounding box
    (``bbox_inches="tight"`` per file would lay the figure out and draw it twice for each)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = tuple(out_dir / f"{stem}.{ext}" for ext in _formats)
    dpi = plt.rcParams["savefig.dpi"]
    screen = fig.dpi
    if isinstance(dpi, (int, float)):
        fig.set_dpi(dpi)  # text is measured as the PNG renders it (hinting makes it wider than at 100 dpi)
    fig.draw_without_rendering()  # constrained layout, once
    bbox = fig.get_tightbbox().padded(plt.rcParams["savefig.pad_inches"])
    fig.set_dpi(screen)
    fig.set_layout_engine("none")  # keep the positions just computed
    for path in paths:
        fig.savefig(path, bbox_inches=bbox)
    plt.close(fig)
    return Written(stem=stem, paths=paths, caption=caption)


_SUPERSCRIPT = str.maketrans("-−0123456789", "⁻⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_MATHTEXT_POWER = re.compile(r"^\$\\mathdefault\{(?:([-−]?[0-9.]+)\\times\s*)?10\^\{([-−]?[0-9]+)\}\}\$$")


class PlainLogFormatter(mticker.LogFormatterSciNotation):
    """Matplotlib's log tick labels (10^k, and 2×10^k where a log axis spans few decades) as plain
    text with Unicode superscripts instead of mathtext: the same labels, without parsing and
    laying out TeX for every tick in every draw (a fifth of a BSF figure's time)."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        m = _MATHTEXT_POWER.match(label)
        if m is None:
            return label
        mantissa, exponent = m.groups()
        power = "10" + exponent.translate(_SUPERSCRIPT)
        return f"{mantissa}×{power}" if mantissa else power


def plain_log_labels(axis) -> None:
    """Use :class:`PlainLogFormatter` (matplotlib's defaults otherwise) for the major and minor tick
    labels of a log ``axis``; call it after setting the log scale, which resets the formatters."""
    axis.set_major_formatter(PlainLogFormatter())
    axis.set_minor_formatter(PlainLogFormatter())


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
