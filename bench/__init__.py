"""Benchmarks: each module prints figures (run from the checkout root: `.venv/bin/python -m bench.NAME`)."""
