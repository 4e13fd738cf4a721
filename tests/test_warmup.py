"""The server compiles the training kernel as it starts, in a child process, into the cache it
then loads (no compile holds the server's GIL)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

START_THE_SERVER_LIFESPAN = """
import asyncio
from rlinf.core import algorithms, warmup
from ui.server import lifespan

async def start():
    async with lifespan(None):
        warmup.wait()  # what a run does before its first chunk
asyncio.run(start())
for kernel in (algorithms._train_seeds, algorithms._train_seed):
    print(len(kernel.signatures), sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values()))
"""


def server_start(cache: Path) -> list[list[int]]:
    """Per kernel entry: compiled signatures, cache hits and misses after the server's start alone."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    proc = subprocess.run(
        [sys.executable, "-c", START_THE_SERVER_LIFESPAN],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return [[int(x) for x in line.split()] for line in proc.stdout.splitlines()]


def test_the_server_start_compiles_the_kernel_in_a_child_and_loads_it(tmp_path):
    # the cache starts empty: hits and no misses here are the child's compile, loaded before a run's wait ends
    assert server_start(tmp_path) == [[1, 1, 0], [1, 1, 0]]
    assert list(tmp_path.rglob("algorithms._train_seed-*.nbi"))  # the cache, where numba was told to write it
