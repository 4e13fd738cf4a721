"""A run trained as seed blocks (``train --out``) is the run ``train`` gives, array for array."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from rlinf.core.algorithms import DivergenceError
from rlinf.core.blocks import Lanes
from rlinf.core.columns import EPISODE_COLUMNS
from rlinf.core.config import TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.history import EPISODE_FIELDS, SEED_FIELDS
from rlinf.core.seed_blocks import BlockTraining, block_size
from rlinf.core.training import train
from rlinf.store.export import concat

CONFIGS = [
    TrainConfig(algo="q", seeds=11, seed=3, episodes=120),
    TrainConfig(algo="soft", beta=10, seeds=9, episodes=75, env="CliffWalkingSlippery-v1"),
    TrainConfig(algo="soft", as_printed=True, seeds=5, episodes=60),
    TrainConfig(algo="sarsa", seeds=1, episodes=30),
]


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: f"{c.algo}-{c.seeds}")
def test_the_assembled_run_is_the_run_train_gives(config):
    expected = train(config)
    training = BlockTraining(config)
    tables = list(training.episode_tables())
    run = training.run
    assert len(tables) == len(training.firsts) == -(-config.seeds // block_size(config.seeds))
    for name in SEED_FIELDS + EPISODE_FIELDS:
        assert np.array_equal(getattr(run.history, name), getattr(expected.history, name)), name
    assert np.array_equal(run.state.q, expected.state.q) and np.array_equal(run.state.rng, expected.state.rng)
    assert np.array_equal(run.state.visits, expected.state.visits)
    assert run.episodes_done == run.history.n == config.episodes
    whole = expected.episode_table()
    stacked = concat(tables, EPISODE_COLUMNS)
    for column in EPISODE_COLUMNS:
        assert np.array_equal(stacked[column], whole[column], equal_nan=stacked[column].dtype.kind == "f"), column


def test_tables_of_a_given_number_of_seeds():
    config = TrainConfig(algo="q", seeds=10, episodes=20)
    tables = list(BlockTraining(config).episode_tables(seeds_per_table=4))
    assert [len(np.unique(t["seed"])) for t in tables] == [4, 4, 2]
    assert np.array_equal(np.concatenate([t["seed"] for t in tables]), train(config).episode_table()["seed"])


def test_a_divergence_is_the_one_train_raises():
    above_start = 24  # row 2, col 0: the cell above the start
    config = TrainConfig(algo="q", seeds=6, episodes=120, edits=(CellEdit(above_start, "reward", -1.7e308),))
    with pytest.raises(DivergenceError) as expected:
        train(config)
    with pytest.raises(DivergenceError) as raised:
        list(BlockTraining(config).blocks())
    assert str(raised.value) == str(expected.value)


def test_stopping_early_cancels_the_blocks_not_started():
    training = BlockTraining(TrainConfig(algo="q", seeds=64, episodes=200))
    blocks = training.blocks()
    next(blocks)
    blocks.close()
    assert all(f.done() or f.running() for f in training._futures)
    for f in training._futures:
        if not f.cancelled():
            f.result(timeout=60)
    assert any(f.cancelled() for f in training._futures)


def test_lanes_hold_at_most_their_width_on_the_pool_and_start_in_order():
    lanes, lock, running, peak, order = Lanes(width=2), threading.Lock(), [0], [0], []

    def task(i: int) -> int:
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
            order.append(i)
        time.sleep(0.02)
        with lock:
            running[0] -= 1
        return i

    futures = [lanes.submit(task, i) for i in range(8)]
    assert futures[7].cancel()  # still queued in the lanes: cancellable
    assert [f.result(timeout=30) for f in futures[:7]] == list(range(7))
    assert peak[0] <= 2 and order == list(range(7))
