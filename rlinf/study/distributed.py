"""Beyond one machine: a study's trainings cut into (config, seed block) cells, run as Ray tasks.

Every seed has its own RNG stream, so a block of seeds trained anywhere gives exactly the rows
those seeds give in one local run, and the blocks of a config stacked in seed order are its
local history bit for bit. A cell is a whole block trained over all its episodes (seconds of
work, not one episode), so scheduling costs little. Ray retries the cells of a worker that
died (``max_retries``); each cell's result is taken once, by its index, as cells finish.

Ray is optional (``pip install 'rlinf[ray]'``) and imported only here, only when asked for.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult
from rlinf.core.blocks import Lanes, stack_chunks, train_blocks
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.history import History
from rlinf.core.progress import Progress, advance
from rlinf.core.seed_blocks import BlockTraining
from rlinf.core.training import TrainingRun, build_mdp, hyper_of

RAY_EXTRA = "rlinf[ray]"
NO_RAY = f"--ray needs Ray, which is not installed: pip install '{RAY_EXTRA}'"
LOCAL = "local"
"""``--ray`` without an address: a Ray instance started for the call on this machine (loopback)."""
BLOCK_SEEDS = 8
"""Seeds per cell: a few seconds of training, enough to dwarf a task's scheduling cost."""
MAX_RETRIES = 3
"""How often a cell whose worker died is tried again before the sweep fails."""


def seed_blocks(config: TrainConfig, block_seeds: int = BLOCK_SEEDS) -> list[TrainConfig]:
    """``config`` cut into configs of at most ``block_seeds`` consecutive seeds each."""
    return [
        config.with_(seed=first, seeds=min(block_seeds, config.seed + config.seeds - first))
        for first in range(config.seed, config.seed + config.seeds, block_seeds)
    ]


def cell_seeds(seeds: list[int], ray_address: str | None, block_seeds: int = BLOCK_SEEDS) -> list[list[int]]:
    """The seeds a study's cells train: all in one cell locally (every core), blocks of
    ``block_seeds`` on Ray."""
    if ray_address is None:
        return [list(seeds)]
    return [list(seeds[i : i + block_seeds]) for i in range(0, len(seeds), block_seeds)]


def train_cell(config: TrainConfig) -> tuple[ChunkResult, AgentState]:
    """One cell: every episode of ``config``'s seeds on one core (Ray gives each task a core),
    and the learner state it ends in."""
    mdp = build_mdp(config)
    state = AgentState.fresh(mdp, config.seed_list)
    chunk = train_blocks(mdp, state, hyper_of(config, mdp), config.episodes, workers=1)
    return chunk, state


class CellGather:
    """The seed-block cells of several configs, arriving in any order: a config's run is whole,
    and handed out once, when its last cell has arrived."""

    def __init__(self, configs: Sequence[TrainConfig]) -> None:
        self.configs = list(configs)
        self.cells = [(i, block) for i, config in enumerate(self.configs) for block in seed_blocks(config)]
        self._parts: dict[int, dict[int, tuple[ChunkResult, AgentState]]] = {i: {} for i in range(len(self.configs))}
        self.runs: dict[int, TrainingRun] = {}

    @property
    def blocks(self) -> list[TrainConfig]:
        return [block for _, block in self.cells]

    def add(self, k: int, result: tuple[ChunkResult, AgentState]) -> TrainingRun | None:
        """Cell ``k``'s result; the config's whole run if that was its last cell, else None."""
        i = self.cells[k][0]
        parts = self._parts[i]
        if k in parts:
            raise ValueError(f"cell {k} arrived twice")
        parts[k] = result
        if len(parts) < sum(1 for j, _ in self.cells if j == i):
            return None
        ordered = [parts[key] for key in sorted(parts)]
        run = TrainingRun.start(self.configs[i])
        run.state = AgentState(
            *(np.concatenate([getattr(s, f) for _, s in ordered]) for f in ("q", "rng", "visits")),
            episode=ordered[0][1].episode,
        )
        run.history.append(stack_chunks([c for c, _ in ordered]), run.hyper, 0)
        self.runs[i] = run
        return run


def train_histories(
    configs: Sequence[TrainConfig],
    *,
    ray_address: str | None = None,
    on_progress: Progress | None = None,
    on_trained: Callable[[TrainingRun], None] | None = None,
) -> list[History]:
    """Each config trained to the end: locally (every core, seed blocks of all configs queued at once) or, with
    ``ray_address``, as seed-block cells on Ray. Same histories either way.

    ``on_progress(done, total)`` counts configs locally and cells on Ray, as they finish (False:
    Cancelled); ``on_trained(run)``, not a progress callback but where the results go, gets each
    config's finished run once (on Ray when its last cell arrives).
    """
    if ray_address is None:  # every (config, seed block) queued for the cores at once: no core idles between configs
        lanes = Lanes()  # the whole study holds at most a block per core on the pool at a time
        trainings = [BlockTraining(config, lanes=lanes) for config in configs]
        histories = []
        try:
            for i, training in enumerate(trainings):
                for _ in training.blocks():
                    pass
                histories.append(training.run.history)
                if on_trained is not None:
                    on_trained(training.run)
                advance(on_progress, i + 1, len(configs))
        finally:
            for training in trainings:
                training.cancel()
        return histories
    gather = CellGather(configs)

    def arrived(k: int, result: tuple[ChunkResult, AgentState]) -> None:
        run = gather.add(k, result)
        if run is not None and on_trained is not None:
            on_trained(run)

    ray_map(train_cell, gather.blocks, address=ray_address, on_progress=on_progress, on_result=arrived)
    return [gather.runs[i].history for i in range(len(gather.configs))]


def ray_map(
    fn: Callable,
    items: Sequence,
    *,
    address: str = LOCAL,
    on_progress: Progress | None = None,
    on_result: Callable[[int, object], None] | None = None,
) -> list:
    """``[fn(item) for item in items]`` as Ray tasks, results in order, ``on_result(index,
    result)`` and then ``on_progress(done, total)`` once as each one arrives (a retried task
    arrives once; False: Cancelled). Uses the Ray session already open in this process if any, else connects to
    ``address`` (``auto``, ``host:port``, or LOCAL) for the call."""
    with ray_session(address) as ray:
        task = ray.remote(max_retries=MAX_RETRIES)(fn)
        pending = {task.remote(item): i for i, item in enumerate(items)}
        results: list = [None] * len(items)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                results[i] = ray.get(ref)
                if on_result is not None:
                    on_result(i, results[i])
            advance(on_progress, len(items) - len(pending), len(items))
        return results


@contextmanager
def ray_session(address: str = LOCAL) -> Iterator:
    """The ray module with a session open: the one already open in this process if any (left
    open), else one connected to ``address`` for the block and shut down after it. A study that
    maps twice (pretraining, then fine-tuning) opens it around both, so Ray starts once."""
    ray = import_ray(local=address == LOCAL)
    if ray.is_initialized():
        yield ray
        return
    if address == LOCAL:
        ray.init(address="local", include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def require_ray() -> None:
    """ConfigError (the same line as :func:`import_ray`'s) unless Ray is installed; imports
    nothing, so a caller can check early without Ray reading its environment yet."""
    try:
        found = importlib.util.find_spec("ray") is not None
    except (ImportError, ValueError):  # a module set to None in sys.modules: not importable
        found = False
    if not found:
        raise ConfigError(NO_RAY)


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
        raise ConfigError(NO_RAY) from None
    return ray
