"""The training kernel compiled before a run needs it, without holding the server's GIL.

On a fresh checkout numba's cache is empty and the first chunk of the first run waits seconds
for the compiler, which also holds the GIL (the server's pages stall meanwhile). The server
calls ``warm_in_background`` as it starts: a child process compiles the kernel into numba's
cache (on the other core), then this process loads it from there in a fraction of a second;
a run that starts meanwhile waits for that (``wait``) instead of compiling a second time.
Every algorithm, world and chunk shares one compiled signature per kernel entry, so one
episode of the cliff covers them all. The cache is written next to the source (``rlinf/core/__pycache__``) when
that is writable, else to numba's user-wide cache directory (``NUMBA_CACHE_DIR`` if set).

``python -m rlinf.core.warmup`` is also README's install step: a fresh checkout then starts
with the cache built, and its first Start never waits for the compiler.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

from rlinf.core import algorithms
from rlinf.core.algorithms import AgentState, train_chunk
from rlinf.core.config import TrainConfig
from rlinf.core.training import build_mdp, hyper_of

CHILD_TIMEOUT_S = 300.0
_started = threading.Event()
_ready = threading.Event()


def warm_kernels() -> None:
    """One episode on CliffWalking through both kernel entries (seeds in one call on this thread,
    and a seed per pool thread): compiles or loads them."""
    config = TrainConfig(episodes=1)
    mdp = build_mdp(config)
    for seeds, threads in (([0], False), ([0, 1], True)):
        train_chunk(mdp, AgentState.fresh(mdp, seeds), hyper_of(config, mdp), 1, threads=threads)


def warm_in_background() -> threading.Thread:
    """Compile in a child process, then load here, on a daemon thread."""
    _started.set()
    thread = threading.Thread(target=_warm, name="rlinf-warm-up", daemon=True)
    thread.start()
    return thread


def wait(timeout: float = CHILD_TIMEOUT_S) -> None:
    """Return once a warm-up this process started is done (at once if none was started)."""
    if _started.is_set():
        _ready.wait(timeout)


def _warm() -> None:
    try:
        subprocess.run(
            [sys.executable, "-m", "rlinf.core.warmup"], capture_output=True, timeout=CHILD_TIMEOUT_S, check=False
        )  # a child that failed leaves the compile to the next line
        warm_kernels()
    finally:
        _ready.set()


def main() -> None:
    """Compile (or load) the kernels and say which, how long it took and where the cache is."""
    t0 = time.perf_counter()
    warm_kernels()
    elapsed = time.perf_counter() - t0
    stats = algorithms._train_seeds.stats
    how = "compiled into" if sum(stats.cache_misses.values()) else "loaded from"
    print(f"rlinf: the training kernel {how} numba's cache in {elapsed:.1f} s ({stats.cache_path})")


if __name__ == "__main__":
    main()
