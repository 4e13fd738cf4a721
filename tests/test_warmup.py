"""The server compiles the training kernel as it starts, into a cache the next start reads."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

START_THE_SERVER_LIFESPAN = """
import asyncio, threading
from rlinf.core import algorithms
from ui.server import lifespan

async def start():
    async with lifespan(None):
        for thread in threading.enumerate():
            if thread.name == "rlinf-warm-up":
                thread.join(300)
asyncio.run(start())
print(len(algorithms._train_seed.signatures), sum(algorithms._train_seed.stats.cache_hits.values()))
"""


def server_start(cache: Path) -> list[int]:
    """Compiled signatures and cache hits of the kernel after the server's start-up alone."""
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
    return [int(x) for x in proc.stdout.split()]


def test_the_server_start_compiles_the_kernel_and_the_next_start_loads_it(tmp_path):
    signatures, hits = server_start(tmp_path)
    assert (signatures, hits) == (1, 0)  # compiled: nothing else in that process called the kernel
    assert list(tmp_path.rglob("algorithms._train_seed-*.nbi"))  # the cache, where numba was told to write it
    assert server_start(tmp_path) == [1, 1]  # the next server loads it
