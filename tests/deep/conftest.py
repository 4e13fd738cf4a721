"""The deep half's tests (rlinf.deep, JAX): every test here is marked `deep`, so the fast loop can
skip them (pytest -m "not deep"). XLA is held to one thread per op: the machine's two cores are shared."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test under tests/deep as `deep`."""
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.fspath).parents:
            item.add_marker(pytest.mark.deep)
