"""Names and order of methods, problems and parameters: pure functions, no plotting library.

:mod:`analysis.load` labels and sorts runs with these and must not import the figure style
(which sets the matplotlib backend on import); :mod:`analysis.style` re-exports them for figures.

A method's **display metadata** (label, colour, order) lives in its optimizer YAML
(``display: {label, colour, order}``, conf/optimizer/*.yaml or a researcher's own config) and is
carried by every run into ``summary.json``. Lookups go, in this order:

1. what the records said (:func:`register`, called by :func:`analysis.load.load` for every run
   whose summary.json or ``.hydra/config.yaml`` carries ``display``);
2. the project's packaged optimizer YAML of that name (records written before display metadata
   existed still get their paper labels);
3. the config name itself, unordered (sorted after every ordered method, alphabetically), with a
   colour chosen by :func:`analysis.style.palette` that no other method of the report has.

Hand-written (no library keeps a label/order registry for plot styles); OmegaConf reads the YAMLs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Mapping

DEFAULT_BASELINE = "cmaes"  # the rank test's baseline unless `python -m analysis --baseline` says otherwise
BASELINE = DEFAULT_BASELINE  # kept for callers of the old name


@dataclass(frozen=True)
class Display:
    """How a method appears in tables and figures. ``colour``/``order`` None: not given."""

    label: str
    colour: str | None = None
    order: float | None = None


_REGISTERED: dict[str, Display] = {}


def parse_display(method: str, node) -> Display | None:
    """Display from a ``display`` mapping ({label, colour, order}; each optional), else None.

    Raises ValueError naming the field for a value of the wrong kind."""
    if node is None:
        return None
    if not isinstance(node, Mapping):
        raise ValueError(f"optimizer.display of {method!r}: expected a mapping {{label, colour, order}}, got {node!r}")
    unknown = set(node) - {"label", "colour", "order"}
    if unknown:
        raise ValueError(f"optimizer.display of {method!r}: unknown keys {sorted(unknown)}; allowed: label, colour, order")
    label, colour, order = node.get("label"), node.get("colour"), node.get("order")
    if label is not None and not isinstance(label, str):
        raise ValueError(f"optimizer.display.label of {method!r}: expected a string, got {label!r}")
    if colour is not None:
        from matplotlib.colors import is_color_like  # pure colour parsing; sets no backend

        if not (isinstance(colour, str) and is_color_like(colour)):
            raise ValueError(f"optimizer.display.colour of {method!r}: expected a matplotlib colour "
                             f"such as '#0072B2' or 'tab:blue', got {colour!r}")
    if order is not None and (isinstance(order, bool) or not isinstance(order, (int, float)) or not math.isfinite(order)):
        raise ValueError(f"optimizer.display.order of {method!r}: expected a number, got {order!r}")
    return Display(label=label or method, colour=colour, order=None if order is None else float(order))


def register(method: str, display: Display) -> None:
    """Use ``display`` for ``method`` from now on (the first registration of a name wins)."""
    _REGISTERED.setdefault(method, display)


def clear_registered() -> None:
    """Forget what records registered (each :func:`analysis.load.load` starts afresh)."""
    _REGISTERED.clear()
    PARAM_UNITS.clear()
    PARAM_LABELS.clear()
    _TERMS.clear()


def disambiguate(methods) -> None:
    """Give methods that would share a label (e.g. a YAML that inherits ``display`` from the
    config it extends) distinct ones: the method whose own packaged YAML gives the label keeps it
    (else the first in display order); the others get " [<config name>]"."""
    seen: dict[str, str] = {}
    owner_first = lambda m: (packaged_display(m) is None or packaged_display(m).label != display(m).label,
                             method_rank(m))
    for method in sorted(set(methods), key=owner_first):
        d = display(method)
        if d.label in seen and seen[d.label] != method:
            _REGISTERED[method] = Display(label=f"{d.label} [{method}]", colour=d.colour, order=d.order)
        else:
            seen[d.label] = method


@lru_cache(maxsize=None)
def packaged_methods() -> list[str]:
    """Names of the project's own optimizer configs (conf/optimizer/*.yaml), sorted."""
    try:
        folder = resources.files("surge_bench.conf").joinpath("optimizer")
        return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))
    except (ModuleNotFoundError, OSError):
        return []


def packaged_display(method: str) -> Display | None:
    """The ``display`` block of the project's own conf/optimizer/<method>.yaml, if there is one."""
    from omegaconf import OmegaConf

    try:
        path = resources.files("surge_bench.conf").joinpath("optimizer", f"{method}.yaml")
        if not path.is_file():
            return None
        node = OmegaConf.to_container(OmegaConf.create(path.read_text())).get("display")
        return parse_display(method, node)
    except (ModuleNotFoundError, OSError, ValueError, AttributeError):
        return None


def display(method: str) -> Display:
    """The display metadata of ``method`` (records, then the packaged YAML, then the bare name)."""
    if method in _REGISTERED:
        return _REGISTERED[method]
    found = packaged_display(method)
    return found if found is not None else Display(label=method)


def method_label(method: str) -> str:
    """Display label of an optimizer config name."""
    return display(method).label


def run_label(method: str, variant: str = "") -> str:
    """Display label of a (method, variant): "SurGE" or "SurGE (eta0=0.3)"."""
    base = method_label(method)
    return f"{base} ({variant})" if variant else base


def method_rank(method: str) -> tuple:
    """Sort key: methods with a display order by it (then name), unordered ones after, alphabetically."""
    order = display(method).order
    return (0, order, method) if order is not None else (1, 0.0, method)


def sort_key(method: str, variant: str = "") -> tuple:
    """Sort key placing methods in the report's method order, then by variant."""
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


def problem_label(objective: str, problem_variant: str = "") -> str:
    """Display label of a problem: "rosenbrock" or "rosenbrock (surrogate.angle_deg=30)"."""
    return f"{objective} ({problem_variant})" if problem_variant else objective


def problem_sort_key(objective: str, problem_variant: str = "") -> tuple:
    """Problems sort by objective, then the plain problem first, then numerically by their values."""
    return (objective, _variant_key(problem_variant))


# Design parameters and cost terms as the records name them: each run's summary.json carries its
# parameters' units and axis labels and its objective's cost terms (objectives.base.Objective.describe;
# a landscape's summary the units and labels); :func:`analysis.load.load` registers them. Records
# written before they were carried fall back to the raw name, no unit, and terms in column order.
PARAM_UNITS: dict[str, str] = {}
PARAM_LABELS: dict[str, str] = {}
_TERMS: dict[str, None] = {}  # cost terms in the order records named them


def register_params(names, units=(), labels=()) -> None:
    """Units and labels of design parameters from a record (the first record naming one wins; an
    empty unit or a missing label names nothing)."""
    for i, name in enumerate(names):
        if i < len(units) and units[i]:
            PARAM_UNITS.setdefault(name, units[i])
        if i < len(labels) and labels[i]:
            PARAM_LABELS.setdefault(name, labels[i])


def register_terms(terms) -> None:
    """A record's cost terms, in its objective's order (after the ones already registered)."""
    _TERMS.update(dict.fromkeys(terms))


def registered_terms() -> tuple[str, ...]:
    """The cost terms the loaded records named, in order of first appearance."""
    return tuple(_TERMS)


def param_label(name: str, unit: str | None = None) -> str:
    """Axis label of a design parameter, with its unit in brackets when it has one."""
    unit = unit if unit else PARAM_UNITS.get(name, "")
    text = PARAM_LABELS.get(name, name)
    return f"{text} [{unit}]" if unit else text
