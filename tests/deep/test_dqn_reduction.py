"""Reduction to the tabular case: on one-hot CliffWalking a Q-network is a table, so DQN must reach
value iteration's Q and soft DQN soft value iteration's (rlinf.solve, the same β and γ).

γ = 0.5 keeps the fixed point a few backups deep (the test runs in seconds); behaviour is uniform
with exploring starts, so every (state, action) is in the replay buffer. Tolerance: 1.0 in reward
units, 1% of the cliff's 100; soft and hard references differ by 2.5 on average at
β = 0.5, so a learner that backed up the wrong V fails. Only the learner's output comes from rlinf.deep."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rlinf
from rlinf.deep import dqn, driver
from rlinf.deep.cliff_jax import Cliff

BETA, GAMMA = 0.5, 0.5
TOLERANCE = 1.0
STANDABLE = np.arange(37)
"""CliffWalking's cells 0..36: the three upper rows and the start; 37..46 are cliff, 47 the goal."""


def learned_q(beta: float | None) -> np.ndarray:
    world = Cliff(features="onehot", max_steps=50, start="uniform")
    cfg = dqn.Config(
        steps=12_000,
        num_envs=4,
        beta=beta,
        gamma=GAMMA,
        lr=1e-3,
        learning_starts=500,
        target_period=100,
        eps_start=1.0,
        eps_end=1.0,
    )
    init, run, q = dqn.make(world, cfg)
    carry, _ = driver.train(init, run, [0, 1], cfg.iterations, chunk=cfg.iterations)
    cells = jax.nn.one_hot(jnp.arange(48), 48)
    return np.asarray(jax.vmap(lambda p: q(p, cells))(carry.params))  # [seed, state, action]


@pytest.mark.parametrize(("beta", "method", "other"), [(None, "hard", "soft"), (BETA, "soft", "hard")])
def test_dqn_converges_to_the_exact_q(beta, method, other):
    exact = {m: rlinf.solve("CliffWalking-v1", m, beta=BETA, gamma=GAMMA).solution.q for m in ("hard", "soft")}
    exact["soft"] = exact["soft"] / BETA  # solve's soft Q is β-scaled; the network's is in reward units
    assert np.abs(exact["soft"] - exact["hard"])[STANDABLE].mean() > 2.5
    q = learned_q(beta)
    error = np.abs(q[:, STANDABLE] - exact[method][STANDABLE]).max(axis=(1, 2))
    assert np.all(error < TOLERANCE), error
    assert np.all(np.abs(q[:, STANDABLE] - exact[other][STANDABLE]).mean(axis=(1, 2)) > TOLERANCE)
