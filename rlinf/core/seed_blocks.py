"""A run trained as independent blocks of seeds, one block per core at a time, handed over in
seed order as each finishes, so that a writer formats the finished blocks while the next ones
train (``train --out``: training is parallel, formatting text holds the GIL).

Every seed has its own RNG stream and chunked training is bit for bit one long call, so the
assembled run (Q, RNG states, visits, history) is the run ``training.train`` gives, byte for
byte in every file written from it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from concurrent.futures import Future

from rlinf.core.algorithms import DivergenceError, train_chunk
from rlinf.core.blocks import CORES, Lanes, padded_fresh
from rlinf.core.config import TrainConfig
from rlinf.core.history import EPISODE_FIELDS, SEED_FIELDS, History
from rlinf.core.progress import Progress, go_on
from rlinf.core.training import TrainingRun, episode_table

CHUNK_EPISODES = 10_000
"""Episodes per kernel call: long calls, so a worker rarely needs the GIL a writer holds."""
TRAIN_CHUNK_EPISODES = 50
"""``training.train``'s chunk: a diverging block is trained again in these, so that its error
names the episodes ``train`` would name."""
GIL_HANDOFF_S = 0.0002
"""Python's switch interval while a writer formats text beside training workers (default 5 ms):
a worker back from the kernel waits at most this long for the GIL."""


def block_size(n_seeds: int, workers: int = CORES) -> int:
    """Seeds per block: about four blocks per worker, so the last ones to finish are small."""
    return max(1, min(8, -(-n_seeds // (4 * workers))))


class BlockTraining:
    """Train ``config``'s seeds in blocks on the kernel pool, started at construction, at most a
    block per core at a time (``lanes``, which a study's configs share: other users of the pool
    get their turn between blocks).

    ``blocks()`` yields each finished block (a TrainingRun of some seeds, sharing the model) in
    seed order and copies it into ``run``, the whole run, complete once ``blocks()`` is exhausted.
    """

    def __init__(self, config: TrainConfig, run_id: str | None = None, lanes: Lanes | None = None) -> None:
        self.run = TrainingRun.start(config, run_id)
        lanes = lanes or Lanes()
        size = block_size(config.seeds)
        self.firsts = list(range(0, config.seeds, size))
        self._futures: list[Future] = [
            lanes.submit(self._train, first, min(size, config.seeds - first)) for first in self.firsts
        ]

    def _train(self, first: int, n_seeds: int) -> TrainingRun:
        try:
            return self._train_in(first, n_seeds, CHUNK_EPISODES)
        except DivergenceError:
            return self._train_in(first, n_seeds, TRAIN_CHUNK_EPISODES)

    def _train_in(self, first: int, n_seeds: int, chunk_episodes: int) -> TrainingRun:
        run, config = self.run, self.run.config.with_(seed=self.run.config.seed + first, seeds=n_seeds)
        block = TrainingRun(
            config=config,
            run_id=run.run_id,
            mdp=run.mdp,
            hyper=run.hyper,
            state=padded_fresh(run.mdp, config.seed_list),
            history=History(n_seeds, config.episodes),
        )
        while block.episodes_done < config.episodes:
            n = min(chunk_episodes, config.episodes - block.episodes_done)
            block.history.append(train_chunk(block.mdp, block.state, block.hyper, n, threads=False), block.hyper, 0)
        return block

    def blocks(self, on_progress: Progress | None = None) -> Iterator[TrainingRun]:
        """The finished blocks in seed order; ``on_progress(seeds_done, seeds)`` after each (False:
        no more blocks). A divergence is raised as ``training.train`` raises it: the one in the
        earliest episodes. Blocks not started when the caller stops early (or fails) are cancelled."""
        run, block = self.run, None
        try:
            for first, future in zip(self.firsts, self._futures):
                try:
                    block = future.result()
                except DivergenceError as exc:
                    raise self._earliest(exc) from None
                self._copy_in(first, block)
                more = go_on(on_progress, first + block.config.seeds, run.config.seeds)
                yield block
                if not more:
                    return
        finally:
            self.cancel()
        for name in EPISODE_FIELDS:
            getattr(run.history, name)[:] = getattr(block.history, name)
        run.history.n = run.state.episode = run.config.episodes

    def cancel(self) -> None:
        """Drop the blocks not started yet (those training finish their block)."""
        for future in self._futures:
            future.cancel()

    def episode_tables(self, seeds_per_table: int | None = None, on_progress: Progress | None = None) -> Iterator[dict]:
        """The run's episodes-CSV columns as the blocks finish: one table per block, or tables of
        ``seeds_per_table`` seeds each (Parquet's row groups follow the tables)."""
        interval = sys.getswitchinterval()
        sys.setswitchinterval(min(interval, GIL_HANDOFF_S))
        try:
            yield from self._tables(seeds_per_table, on_progress)
        finally:
            sys.setswitchinterval(interval)

    def _tables(self, seeds_per_table: int | None, on_progress: Progress | None) -> Iterator[dict]:
        run, first = self.run, 0
        for block in self.blocks(on_progress):
            if seeds_per_table is None:
                yield episode_table(run.run_id, block.config, run.hyper.gamma, block.history.view())
                continue
            done = block.config.seed - run.config.seed + block.config.seeds
            while done - first >= seeds_per_table or (done == run.config.seeds and first < done):
                n = min(seeds_per_table, done - first)
                yield self._table(first, n, block.history)
                first += n

    def _table(self, first: int, n_seeds: int, per_episode: History) -> dict:
        """Episodes-CSV columns of seeds ``first``.. of the whole run (filled that far)."""
        whole, episodes = self.run, self.run.config.episodes
        part = History.from_arrays(
            **{name: getattr(whole.history, name)[first : first + n_seeds, :episodes] for name in SEED_FIELDS},
            **{name: getattr(per_episode, name)[:episodes] for name in EPISODE_FIELDS},
        )
        seeds = whole.config.with_(seed=whole.config.seed + first, seeds=n_seeds)
        return episode_table(whole.run_id, seeds, whole.hyper.gamma, part)

    def _copy_in(self, first: int, block: TrainingRun) -> None:
        rows, whole = slice(first, first + block.config.seeds), self.run
        for name in SEED_FIELDS:
            getattr(whole.history, name)[rows] = getattr(block.history, name)
        whole.state.q[rows], whole.state.rng[rows], whole.state.visits[rows] = (
            block.state.q,
            block.state.rng,
            block.state.visits,
        )

    def _earliest(self, first: DivergenceError) -> DivergenceError:
        """Of every block's divergence, the one in the earliest chunk (the others are waited for)."""
        errors = [first]
        for future in self._futures:
            if not future.cancel() and isinstance(future.exception(), DivergenceError):
                errors.append(future.exception())
        return min(errors, key=lambda exc: exc.episode0)
