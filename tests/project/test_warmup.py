"""The server compiles the training kernel as it starts, in a child process, into the cache it
then loads (no compile holds the server's GIL)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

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


def server_start(cache: Path | str, checkout: Path = ROOT) -> list[list[int]]:
    """Per kernel entry: compiled signatures, cache hits and misses after the server's start alone
    (numba's cache in ``cache``; "": next to the source)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    proc = subprocess.run(
        [sys.executable, "-c", START_THE_SERVER_LIFESPAN],
        cwd=checkout,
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


def test_readme_install_step_builds_the_cache_a_fresh_checkout_then_starts_with(tmp_path):
    checkout = tmp_path / "checkout"  # the library and the server's glue, as a fresh clone has them: no cache
    for package in ("rlinf", "ui"):
        shutil.copytree(ROOT / package, checkout / package, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "NUMBA_CACHE_DIR": ""}  # numba's default: the cache next to the source
    step = subprocess.run(
        [sys.executable, "-m", "rlinf.core.warmup"], cwd=checkout, env=env, capture_output=True, text=True, timeout=600
    )
    assert step.returncode == 0, step.stderr
    cache = checkout / "rlinf" / "core" / "__pycache__"
    assert step.stdout.startswith("rlinf: the training kernel compiled into numba's cache"), step.stdout
    assert str(cache) in step.stdout
    assert list(cache.glob("algorithms._train_seeds-*.nbi"))
    # the server's start in that checkout finds it: its child and then the server load, neither compiles
    assert server_start("", checkout) == [[1, 1, 0], [1, 1, 0]]


def test_readme_installs_with_the_step_before_the_first_start():
    readme = (ROOT / "README.md").read_text().splitlines()
    install = next(line for line in readme if "pip install -r requirements.txt" in line)  # the first command
    assert install.index("python -m rlinf.core.warmup") < install.index("streamlit run app.py"), install
