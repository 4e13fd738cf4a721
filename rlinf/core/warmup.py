"""The training kernel compiled (or loaded from numba's cache) before a run needs it.

On a fresh checkout numba's cache is empty and the first chunk of the first run waits seconds
for the compiler; the dashboard's server calls ``warm_kernels`` on a thread as it starts, so
the compile overlaps the first page load. Every algorithm, world and chunk shares one compiled
signature, so one episode of the cliff covers them all. The cache is written next to the source
(``rlinf/core/__pycache__``) when that is writable, else to numba's user-wide cache directory
(``NUMBA_CACHE_DIR`` if set).
"""

from __future__ import annotations

import threading

from rlinf.core.algorithms import AgentState, train_chunk
from rlinf.core.config import TrainConfig
from rlinf.core.training import build_world, hyper_of


def warm_kernels() -> None:
    """Train one episode of one seed on CliffWalking: compiles or loads ``_train_seed``."""
    config = TrainConfig(episodes=1)
    mdp = build_world(config)
    train_chunk(mdp, AgentState.fresh(mdp, [0]), hyper_of(config, mdp), 1, threads=False)


def warm_in_background() -> threading.Thread:
    """``warm_kernels`` on a daemon thread (a run started meanwhile waits for the same compile)."""
    thread = threading.Thread(target=warm_kernels, name="rlinf-warm-up", daemon=True)
    thread.start()
    return thread
