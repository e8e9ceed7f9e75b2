"""Committed results come from committed code: what is written into ``docs/results/`` (``python -m
analysis --out``, ``python -m mups_tools.policy_report`` with its run folder there) is refused with one
line (exit 2) when this checkout or a record it reads carries a ``-dirty`` ``git_commit``
(:func:`surge_bench.provenance.git_commit`), unless explicitly allowed (``--allow-dirty`` /
``allow_dirty=true``). Written here: a path check and a string test, nothing a library offers."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from surge_bench.provenance import git_commit

RESULTS_DIR = Path(__file__).resolve().parent.parent / "docs" / "results"  # the committed reports


def dirty_results_refusal(out: Path, recorded: Iterable[str | None] = (), allow_dirty: bool = False,
                          current: str | None = "HEAD", results_dir: Path = RESULTS_DIR) -> str | None:
    """Why ``out`` may not receive committed results, or None: writing into ``docs/results/`` needs the
    current checkout and every recorded ``git_commit`` (the runs a report reads) clean, unless
    ``allow_dirty``. ``current="HEAD"`` asks git; tests pass the commit string."""
    if allow_dirty:
        return None
    try:
        Path(out).resolve().relative_to(Path(results_dir).resolve())
    except ValueError:
        return None
    current = git_commit() if current == "HEAD" else current
    dirty = sorted({c for c in recorded if isinstance(c, str) and c.endswith("-dirty")})
    where = []
    if isinstance(current, str) and current.endswith("-dirty"):
        where.append(f"this checkout is {current[:12]}-dirty")
    if dirty:
        where.append(f"its inputs record {', '.join(c[:12] + '-dirty' for c in dirty)}")
    if not where:
        return None
    return (f"{out}: committed results come from committed code, but {' and '.join(where)}; "
            "commit and regenerate, or allow it explicitly (analysis: --allow-dirty; policy_report: allow_dirty=true)")


class CommittedResultsGuard(Callback):
    """Hydra callback of the tools that may write a report into docs/results/ (``policy_report``): refuses
    a ``hydra.run.dir`` there from a dirty checkout before Hydra writes a byte (listed before the
    run-folder guard, so nothing is claimed either)."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        from objectives.space import ConfigError
        from surge_bench.cli import config_error_exit

        run_dir = Path(OmegaConf.select(config, "hydra.run.dir"))
        refusal = dirty_results_refusal(run_dir, (), bool(OmegaConf.select(config, "allow_dirty", default=False)))
        if refusal:
            config_error_exit(ConfigError(f"hydra.run.dir: {refusal}"))
