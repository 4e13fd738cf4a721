"""The bench/ commands stay runnable: each imports cleanly as ``bench.NAME`` (benchmarks are not
timed tests; this only catches a command broken by a refactor, as a lint pass once broke the load
test's imports)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


@pytest.mark.parametrize("script", sorted(p.stem for p in BENCH.glob("*.py") if p.stem != "__init__"), ids=str)
def test_a_bench_command_imports(script: str):
    module = importlib.import_module(f"bench.{script}")  # the commands run only under __main__
    assert script.startswith("_") or callable(getattr(module, "main", None))
