"""Hydra config tree, shipped as package data so an installed surge-bench finds it."""
