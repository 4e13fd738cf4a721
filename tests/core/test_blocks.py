"""Every core: seeds trained by several workers give, bit for bit, what one seed at a time on
the calling thread gives (each seed's own RNG stream), and a chunk stays all or nothing."""

from __future__ import annotations

import numpy as np
import pytest

from rlinf.core.algorithms import AgentState, DivergenceError, train_chunk
from rlinf.core.blocks import stack_chunks, train_blocks
from rlinf.core.config import ALGOS, TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.training import build_mdp, hyper_of, train

SEEDS = [3, 4, 5, 6, 7, 11, 12]


def one_seed_at_a_time(mdp, hyper, seeds, episodes):
    """The one-thread reference: each seed alone through train_chunk, results stacked."""
    states, chunks = [], []
    for seed in seeds:
        state = AgentState.fresh(mdp, [seed])
        chunks.append(train_chunk(mdp, state, hyper, episodes))
        states.append(state)
    return states, chunks


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("workers", [1, 2, 3])
def test_any_number_of_workers_gives_the_one_thread_result(algo, workers):
    config = TrainConfig(algo=algo, env="CliffWalkingSlippery-v1", episodes=60, beta=2.0, max_steps=400)
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    states, chunks = one_seed_at_a_time(mdp, hyper, SEEDS, 60)
    state = AgentState.fresh(mdp, SEEDS)
    first = train_blocks(mdp, state, hyper, 25, workers=workers)
    second = train_blocks(mdp, state, hyper, 35, workers=workers)
    assert (first.episode0, second.episode0, state.episode) == (0, 25, 60)
    for name in ("returns", "lengths", "truncated", "entropy"):
        expected = np.concatenate([getattr(c, name) for c in chunks])
        got = np.concatenate([getattr(first, name), getattr(second, name)], axis=1)
        assert np.array_equal(got, expected), name
    assert np.array_equal(state.q, np.concatenate([s.q for s in states]))
    assert np.array_equal(state.rng, np.concatenate([s.rng for s in states]))
    assert np.array_equal(state.visits, np.concatenate([s.visits for s in states]))


def test_training_runs_use_every_core_and_keep_the_bits():
    config = TrainConfig(algo="soft", episodes=80, seeds=6, seed=9, beta=3.0, max_steps=300)
    run = train(config, chunk_episodes=30)
    mdp = build_mdp(config)
    states, chunks = one_seed_at_a_time(mdp, hyper_of(config, mdp), config.seed_list, 80)
    assert np.array_equal(run.history.returns[:, :80], np.concatenate([c.returns for c in chunks]))
    assert np.array_equal(run.state.q, np.concatenate([s.q for s in states]))


@pytest.mark.parametrize("workers", [1, 2])
def test_a_cancelled_chunk_changes_nothing(workers):
    config = TrainConfig(algo="q", episodes=10)
    mdp = build_mdp(config)
    state = AgentState.fresh(mdp, SEEDS)
    train_blocks(mdp, state, hyper_of(config, mdp), 5, workers=workers)
    before = state.copy()
    assert train_blocks(mdp, state, hyper_of(config, mdp), 5, np.ones(1, dtype=np.uint8), workers=workers) is None
    assert state.episode == before.episode == 5
    assert np.array_equal(state.q, before.q) and np.array_equal(state.rng, before.rng)
    assert np.array_equal(state.visits, before.visits)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_diverging_chunk_raises_and_changes_nothing(workers):
    above_start = 24  # row 2, col 0: the cell above the start
    config = TrainConfig(algo="q", episodes=50, edits=(CellEdit(above_start, "reward", -1.7e308),))
    mdp = build_mdp(config)
    state = AgentState.fresh(mdp, SEEDS)
    before = state.copy()
    with pytest.raises(DivergenceError, match="overflowed to inf/NaN"):
        train_blocks(mdp, state, hyper_of(config, mdp), 50, workers=workers)
    assert state.episode == 0
    assert np.array_equal(state.q, before.q) and np.array_equal(state.rng, before.rng)


def test_stack_chunks_keeps_seed_order():
    config = TrainConfig(algo="sarsa", episodes=20)
    mdp = build_mdp(config)
    _, chunks = one_seed_at_a_time(mdp, hyper_of(config, mdp), SEEDS, 20)
    stacked = stack_chunks(chunks)
    assert stacked.returns.shape == (len(SEEDS), 20)
    assert [row.tolist() for row in stacked.lengths] == [c.lengths[0].tolist() for c in chunks]
    assert np.array_equal(stacked.epsilon, chunks[0].epsilon)
