"""Beyond one machine: a study's trainings cut into (config, seed block) cells, run as Ray tasks.

Every seed has its own RNG stream, so a block of seeds trained anywhere gives exactly the rows
those seeds give in one local run, and the blocks of a config stacked in seed order are its
local history bit for bit. A cell is a whole block trained over all its episodes (seconds of
work, not one episode), so scheduling costs little. Ray retries the cells of a worker that
died (``max_retries``); each cell's result is taken once, by its index, as cells finish.

Ray is optional (``pip install 'rlinf[ray]'``) and imported only here, only when asked for.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

from rlinf.core.algorithms import AgentState, ChunkResult
from rlinf.core.blocks import stack_chunks, train_blocks
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.history import History
from rlinf.core.training import build_world, hyper_of, train

RAY_EXTRA = "rlinf[ray]"
LOCAL = "local"
"""``--ray`` without an address: a Ray instance started for the call on this machine (loopback)."""
BLOCK_SEEDS = 8
"""Seeds per cell: a few seconds of training, enough to dwarf a task's scheduling cost."""
MAX_RETRIES = 3
"""How often a cell whose worker died is tried again before the sweep fails."""


def seed_blocks(config: TrainConfig, block_seeds: int = BLOCK_SEEDS) -> list[TrainConfig]:
    """``config`` cut into configs of at most ``block_seeds`` consecutive seeds each."""
    return [config.with_(seed=first, seeds=min(block_seeds, config.seed + config.seeds - first))
            for first in range(config.seed, config.seed + config.seeds, block_seeds)]  # fmt: skip


def cell_seeds(seeds: list[int], ray_address: str | None, block_seeds: int = BLOCK_SEEDS) -> list[list[int]]:
    """The seeds a study's cells train: all in one cell locally (every core), blocks of
    ``block_seeds`` on Ray."""
    if ray_address is None:
        return [list(seeds)]
    return [list(seeds[i : i + block_seeds]) for i in range(0, len(seeds), block_seeds)]


def train_cell(config: TrainConfig) -> ChunkResult:
    """One cell: every episode of ``config``'s seeds on one core (Ray gives each task a core)."""
    mdp = build_world(config)
    return train_blocks(
        mdp,
        AgentState.fresh(mdp, config.seed_list),
        hyper_of(config, mdp),
        config.episodes,
        workers=1,
    )


def train_histories(configs: Sequence[TrainConfig], *, ray_address: str | None = None,
                    on_progress: Callable[[int, int], None] | None = None) -> list[History]:  # fmt: skip
    """Each config trained to the end: locally (every core, one config after another) or, with
    ``ray_address``, as seed-block cells on Ray. Same histories either way.

    ``on_progress(done, total)`` counts configs locally and cells on Ray, as they finish.
    """
    if ray_address is None:
        histories = []
        for i, config in enumerate(configs):
            histories.append(train(config).history)
            if on_progress is not None:
                on_progress(i + 1, len(configs))
        return histories
    cells = [(i, block) for i, config in enumerate(configs) for block in seed_blocks(config)]
    results = ray_map(
        train_cell, [block for _, block in cells], address=ray_address, on_progress=on_progress
    )
    histories = []
    for i, config in enumerate(configs):
        chunk = stack_chunks([r for (j, _), r in zip(cells, results) if j == i])
        history = History(config.seeds, config.episodes)
        history.append(chunk, hyper_of(config, build_world(config)), 0)
        histories.append(history)
    return histories


def ray_map(fn: Callable, items: Sequence, *, address: str = LOCAL,
            on_progress: Callable[[int, int], None] | None = None) -> list:  # fmt: skip
    """``[fn(item) for item in items]`` as Ray tasks, results in order, ``on_progress(done,
    total)`` as each one arrives. Uses the Ray session already open in this process if any,
    else connects to ``address`` (``auto``, ``host:port``, or LOCAL) for the call."""
    ray = import_ray(local=address == LOCAL)
    opened = not ray.is_initialized()
    if opened:
        if address == LOCAL:
            ray.init(address="local", include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(max_retries=MAX_RETRIES)(fn)
        pending = {task.remote(item): i for i, item in enumerate(items)}
        results: list = [None] * len(items)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                results[pending.pop(ref)] = ray.get(ref)
            if on_progress is not None:
                on_progress(len(items) - len(pending), len(items))
        return results
    finally:
        if opened:
            ray.shutdown()


def import_ray(local: bool = False):
    """The ray module, or ConfigError (one line naming the extra) when it is not installed.

    ``local``: a Ray started here for the call listens on loopback only
    (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` makes Ray take 127.0.0.1 as this node's address,
    as it does on a laptop); a driver joining a cluster keeps its reachable address."""
    if local:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        raise ConfigError(
            f"--ray needs Ray, which is not installed: pip install '{RAY_EXTRA}'"
        ) from None
    return ray
