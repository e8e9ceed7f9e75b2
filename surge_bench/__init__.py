"""surge-bench: a CPU-first benchmark harness for surrogate-gradient-guided co-design optimizers."""
__version__ = "0.1.0"

# Resolvers the configs use (${surge_bench.uid:}, ${surge_bench.cores:}); registered on import so
# that every entry point and every launcher's worker process has them before a config resolves.
from surge_bench.resources import register_resolvers as _cores
from surge_bench.run_dir import register_resolvers as _uid
from surge_bench.slurm_config import register as _slurm_schema

_cores()
_uid()
_slurm_schema()  # hydra/launcher/surge_slurm, the base of hydra/launcher=slurm
