"""The bench/ commands stay runnable: each imports cleanly (benchmarks are not timed tests; this
only catches a command broken by a refactor, as a lint pass once broke the load test's imports)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.mark.parametrize("script", sorted(p.name for p in BENCH.glob("*.py")), ids=str)
def test_a_bench_command_imports(script: str, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(BENCH))
    name = f"bench_{script[:-3]}"
    spec = importlib.util.spec_from_file_location(name, BENCH / script)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)  # dataclasses look their module up
    spec.loader.exec_module(module)  # the commands run only under __main__
    assert script.startswith("_") or callable(getattr(module, "main", None))
