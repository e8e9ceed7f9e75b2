"""``hydra/launcher=slurm`` wired into Hydra: its schema and its launcher class.

- The schema: Hydra's ``SlurmQueueConf`` plus the bounded-wait settings of
  :mod:`hydra_plugins.surge_bench_slurm._slurm_launcher`, stored as ``hydra/launcher/surge_slurm``
  (the base of ``conf/hydra/launcher/slurm.yaml``), so a misspelt launcher key is refused at composition.
- The class: Hydra instantiates only launchers it found by listing the ``hydra_plugins`` namespace,
  and that listing misses packages installed with ``pip install -e`` (setuptools' editable finder
  cannot be listed), so the class is registered with Hydra's plugin registry here, and handed the
  run-folder functions it calls (``_slurm_launcher.HOOKS``), so the shim imports nothing of the harness.
  Its module's name starts with ``_`` so that Hydra's listing, where it does see the package, skips it:
  without the submitit plugin its import fails, and Hydra printed a "plugin is incompatible or buggy"
  warning on every run of a base install (``pip install -e .``).

Both happen on ``import surge_bench`` when the submitit plugin is installed (``pip install -e
'.[cluster]'``); without it ``hydra/launcher=slurm`` fails to compose, naming the missing base.
"""
from __future__ import annotations

from dataclasses import dataclass


def register() -> None:
    """Store the schema and register the launcher class (a no-op without hydra-submitit-launcher)."""
    try:
        from hydra_plugins.hydra_submitit_launcher.config import SlurmQueueConf
    except ImportError:
        return
    from hydra.core.config_store import ConfigStore
    from hydra.core.plugins import Plugins

    from hydra_plugins.surge_bench_slurm import _slurm_launcher as slurm_launcher
    from hydra_plugins.surge_bench_slurm._slurm_launcher import RecordHooks, SlurmLauncher
    from surge_bench.records import now_iso, write_json
    from surge_bench.run_dir import complete_with, config_hash, read_summary
    from surge_bench.signals import on_stop

    @dataclass
    class SurgeSlurmConf(SlurmQueueConf):
        _target_: str = f"{SlurmLauncher.__module__}.{SlurmLauncher.__name__}"
        queue_poll_s: float = 15.0  # how often squeue is asked which jobs are still queued or running
        result_grace_s: float = 60.0  # after a job left the queue, how long its result file may take

    ConfigStore.instance().store(group="hydra/launcher", name="surge_slurm", node=SurgeSlurmConf,
                                 provider="surge_bench")
    Plugins.instance().register(SlurmLauncher)
    slurm_launcher.HOOKS = RecordHooks(complete_with=complete_with, config_hash=config_hash, read_summary=read_summary,
                                       write_json=write_json, now_iso=now_iso, on_stop=on_stop)
