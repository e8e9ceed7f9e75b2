"""surge-bench: a CPU-first benchmark harness for surrogate-gradient-guided co-design optimizers."""
__version__ = "0.1.0"
