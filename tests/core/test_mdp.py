"""The compiled model against gymnasium itself: same outcomes, same probabilities, same geometry."""

from __future__ import annotations

import math
from collections import Counter, defaultdict

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from rlinf.core.mdp import EnvError, TabularMDP, compile_env, make_env

TOY_TEXT = ["CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "Taxi-v4"]
N_STOCHASTIC = 1000
"""env.step samples per stochastic (state, action)."""
N_DETERMINISTIC = 10


def outcome_table(mdp: TabularMDP, s: int, a: int) -> dict[tuple[int, float, bool], float]:
    """(next state, reward, terminated) -> total probability, as the compiled model says."""
    table: dict[tuple[int, float, bool], float] = defaultdict(float)
    for k in np.flatnonzero(mdp.prob[s, a] > 0):
        key = (int(mdp.next_state[s, a, k]), float(mdp.reward[s, a, k]), bool(mdp.terminated[s, a, k]))
        table[key] += float(mdp.prob[s, a, k])
    return table


@pytest.mark.parametrize("env_id", TOY_TEXT)
def test_compiled_arrays_equal_the_p_table(env_id):
    env = gym.make(env_id)
    table = env.unwrapped.P
    mdp = compile_env(env)
    n_s, n_a = env.observation_space.n, env.action_space.n
    assert mdp.prob.shape[:2] == (n_s, n_a) and mdp.env_id == env_id
    for s in range(n_s):
        for a in range(n_a):
            rows = table[s][a]
            for k, (p, s2, r, done) in enumerate(rows):
                assert mdp.prob[s, a, k] == p
                assert mdp.next_state[s, a, k] == s2
                assert mdp.reward[s, a, k] == r
                assert mdp.terminated[s, a, k] == done
            assert (mdp.prob[s, a, len(rows) :] == 0).all()
    np.testing.assert_array_equal(mdp.start, env.unwrapped.initial_state_distrib)
    np.testing.assert_allclose(mdp.prob.sum(axis=2), 1.0, rtol=0, atol=1e-15)
    assert mdp.prob_cumulative[:, :, -1].tolist() == np.ones((n_s, n_a)).tolist()


@pytest.mark.parametrize("env_id", TOY_TEXT)
def test_compiled_model_gives_gymnasiums_outcomes_with_its_probabilities(env_id):
    """Put the real env in every state, step it many times, compare with the compiled model."""
    env = gym.make(env_id)
    env.reset(seed=20240)
    base = env.unwrapped
    mdp = compile_env(env)
    for s in range(mdp.n_states):
        for a in range(mdp.n_actions):
            expected = outcome_table(mdp, s, a)
            n = N_DETERMINISTIC if len(expected) == 1 else N_STOCHASTIC
            counts: Counter = Counter()
            for _ in range(n):
                base.s = s
                s2, r, terminated, _, _ = env.step(a)
                counts[(int(s2), float(r), bool(terminated))] += 1
            unexpected = set(counts) - set(expected)
            assert not unexpected, (s, a, unexpected)
            for key, p in expected.items():
                freq = counts[key] / n
                assert abs(freq - p) <= 4.5 * math.sqrt(p * (1 - p) / n) + 1e-12, (s, a, key, freq, p)


@pytest.mark.parametrize("env_id", ["FrozenLake-v1", "Taxi-v4"])
def test_start_distribution_matches_reset(env_id):
    env = gym.make(env_id)
    mdp = compile_env(env)
    env.reset(seed=7)
    n = 6000
    counts = np.bincount([env.reset()[0] for _ in range(n)], minlength=mdp.n_states)
    assert set(np.flatnonzero(counts)) <= set(np.flatnonzero(mdp.start))
    sd = np.sqrt(mdp.start * (1 - mdp.start) / n)
    assert (np.abs(counts / n - mdp.start) <= 4.5 * sd + 1e-12).all()


def test_cliff_walking_geometry(cliff_mdp):
    grid = cliff_mdp.grid
    cliff = tuple(range(37, 47))
    assert grid.shape == (4, 12)
    assert grid.start == (36,) and cliff_mdp.start[36] == 1.0
    assert grid.goals == (47,)
    assert grid.hazards == cliff
    assert tuple(np.flatnonzero(grid.unreachable)) == cliff
    entered = set(cliff_mdp.next_state[cliff_mdp.prob > 0].tolist())
    assert entered.isdisjoint(cliff)  # a fall sends the agent back to the start
    assert grid.row_col(36) == (3, 0) and grid.row_col(47) == (3, 11)
    np.testing.assert_array_equal(grid.action_vectors, [[-1, 0], [0, 1], [1, 0], [0, -1]])
    assert tuple(np.flatnonzero(cliff_mdp.terminal)) == (47,)
    assert cliff_mdp.deterministic and cliff_mdp.max_episode_steps is None
    assert cliff_mdp.reward[36, 1, 0] == -100 and cliff_mdp.next_state[36, 1, 0] == 36
    assert not cliff_mdp.terminated[36, 1, 0]
    assert cliff_mdp.terminated[35, 2, 0] and cliff_mdp.next_state[35, 2, 0] == 47


def test_slippery_cliff_and_frozen_lake_and_taxi_shapes(slippery_mdp):
    assert not slippery_mdp.deterministic and slippery_mdp.prob.shape == (48, 4, 3)
    assert tuple(np.flatnonzero(slippery_mdp.grid.unreachable)) == tuple(range(37, 47))
    lake = compile_env("FrozenLake-v1")
    assert lake.grid.shape == (4, 4) and lake.grid.start == (0,) and lake.grid.goals == (15,)
    assert lake.grid.hazards == (5, 7, 11, 12)
    assert tuple(np.flatnonzero(lake.terminal)) == (5, 7, 11, 12, 15)
    assert lake.max_episode_steps == 100
    taxi = compile_env("Taxi-v4")
    assert taxi.grid is None and taxi.n_states == 500 and taxi.n_actions == 6
    assert taxi.max_episode_steps == 200 and taxi.deterministic


class _NoTable(gym.Env):
    """A tiny Discrete env with step/reset but no P table."""

    observation_space = spaces.Discrete(3)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 0.0, True, False, {}


@pytest.mark.parametrize("env", ["CartPole-v1", "Blackjack-v1", _NoTable()], ids=["CartPole", "Blackjack", "custom"])
def test_env_without_p_table_is_refused_naming_p(env):
    with pytest.raises(EnvError) as info:
        compile_env(env)
    message = str(info.value)
    assert "env.unwrapped.P" in message
    assert "\n" not in message


@pytest.mark.parametrize("env_id", ["NoSuchEnv-v0", "FrozenLake-v", "rlinf/Nope-v0", "nosuchmodule:Env-v0", "a\nb-v0"])
def test_unknown_env_is_one_line_env_error(env_id):
    with pytest.raises(EnvError) as info:
        make_env(env_id)
    assert "unknown env" in str(info.value) and "\n" not in str(info.value)
