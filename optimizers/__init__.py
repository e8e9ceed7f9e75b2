"""Optimizer plugins: one class per file, sharing the ask -> evaluate -> tell loop of base.py."""
