"""The benchmark's C reference does the kernel's work: the same episodes, seed for seed."""

from __future__ import annotations

import numpy as np
import pytest

from bench._c_reference import train_c
from rlinf.core.algorithms import AgentState, train_chunk
from rlinf.core.config import TrainConfig
from rlinf.core.training import build_mdp, hyper_of


@pytest.mark.parametrize(
    "config",
    [
        TrainConfig(algo="q", episodes=200),
        TrainConfig(algo="soft", beta=10, episodes=200),
        TrainConfig(algo="soft", beta=0.1, episodes=30, max_steps=3000),
        TrainConfig(algo="soft", beta=1, episodes=100, env="CliffWalkingSlippery-v1"),
    ],
    ids=lambda c: f"{c.algo}-{c.beta:g}-{c.env}",
)
def test_the_c_loop_trains_the_kernels_episodes(config):
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    kernel, c = AgentState.fresh(mdp, [3, 4, 5]), AgentState.fresh(mdp, [3, 4, 5])
    chunk = train_chunk(mdp, kernel, hyper, config.episodes, threads=False)
    out = train_c(mdp, c, hyper, config.episodes)
    for name in ("returns", "lengths", "entropy"):
        assert np.array_equal(getattr(chunk, name), out[name]), name
    assert np.array_equal(chunk.truncated, out["truncated"].astype(bool))
    assert np.array_equal(kernel.q, c.q) and np.array_equal(kernel.rng, c.rng)
    assert np.array_equal(kernel.visits, c.visits) and kernel.episode == c.episode


def test_the_c_loop_refuses_what_it_does_not_implement():
    config = TrainConfig(algo="sarsa", episodes=5)
    mdp = build_mdp(config)
    with pytest.raises(ValueError, match="Q-learning and soft Q-learning"):
        train_c(mdp, AgentState.fresh(mdp, [0]), hyper_of(config, mdp), 5)
