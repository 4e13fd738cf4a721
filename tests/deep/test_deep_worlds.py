"""The deep worlds: the gymnasium multi-goal envs against the reference arithmetic written here, the
JAX twins against the gymnasium envs step for step, and the functional cliff against CliffWalking-v1."""

from __future__ import annotations

import math

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rlinf.deep  # noqa: F401  (registers the ids)
from rlinf.deep.cliff_jax import Cliff
from rlinf.deep.multigoal_jax import MultiGoal

GOALS_HERE = [(5.0, 0.0), (0.0, 5.0), (-5.0, 0.0), (0.0, -5.0)]


def reference_reward(position, action, actuation=30.0, distance=1.0, power=2):
    """rllab's compute_reward, written out: −c_a·|a|² − c_d·min_g |x − g|^power."""
    nearest = min(math.dist(position, g) for g in GOALS_HERE)
    return -actuation * (action[0] ** 2 + action[1] ** 2) - distance * nearest**power


def test_continuous_env_follows_the_reference_dynamics_and_reward():
    env = gym.make("rlinf/MultiGoalContinuous-v0")
    obs, _ = env.reset(seed=3)
    assert np.all(np.abs(obs) < 0.5)
    x = obs.astype(np.float64)
    for action in ([0.5, 0.2], [3.0, -0.1], [0.9, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]):
        clipped = np.clip(action, -1, 1)
        x = np.clip(x + clipped, -7, 7)
        obs, reward, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        np.testing.assert_allclose(obs, x, atol=1e-5)
        reached = min(math.dist(x, g) for g in GOALS_HERE) < 1
        expected = reference_reward(x, clipped) + (10.0 if reached else 0.0)
        assert reward == pytest.approx(expected, rel=1e-5, abs=1e-4)
        assert terminated == reached and not truncated
        if reached:
            assert info["goal"] == 0  # east
            break
    assert terminated


def test_continuous_env_truncates_after_30_steps_and_clips_to_the_plane():
    env = gym.make("rlinf/MultiGoalContinuous-v0", actuation_cost=0.0)
    env.reset(seed=0)
    for t in range(30):
        obs, _, terminated, truncated, _ = env.step(np.array([1.0, 1.0], dtype=np.float32))
        assert not terminated
        assert truncated == (t == 29)
    np.testing.assert_allclose(obs, [7.0, 7.0])


def test_coefficients_are_arguments():
    env = gym.make("rlinf/MultiGoalContinuous-v0", actuation_cost=1.0, distance_cost=0.5, distance_power=1)
    obs, _ = env.reset(seed=1)
    x = np.clip(obs + np.array([0.3, -0.4]), -7, 7)
    _, reward, *_ = env.step(np.array([0.3, -0.4], dtype=np.float32))
    assert reward == pytest.approx(reference_reward(x, (0.3, -0.4), 1.0, 0.5, 1), rel=1e-5)


def test_discrete_env_moves_a_unit_in_nine_directions():
    env = gym.make("rlinf/MultiGoalDiscrete-v0")
    assert env.action_space.n == 9
    obs, _ = env.reset(seed=2)
    x = obs.astype(np.float64)
    for action in range(9):
        angle = (action - 1) * math.pi / 4
        move = (0.0, 0.0) if action == 0 else (math.cos(angle), math.sin(angle))
        x = x + np.array(move)
        obs, reward, *_ = env.step(action)
        np.testing.assert_allclose(obs, x, atol=1e-5)
        assert reward == pytest.approx(reference_reward(x, move), rel=1e-5)


@pytest.mark.parametrize("discrete", [False, True])
def test_jax_twin_agrees_with_the_gymnasium_env_step_for_step(discrete):
    env_id = "rlinf/MultiGoalDiscrete-v0" if discrete else "rlinf/MultiGoalContinuous-v0"
    env = gym.make(env_id)
    world = MultiGoal(discrete=discrete)
    step = jax.jit(world.step)
    rng = np.random.default_rng(0)
    episodes = 0
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        state = world.at(obs)
        for _ in range(40):
            action = int(rng.integers(9)) if discrete else rng.uniform(-1.3, 1.3, 2).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            state, out = step(state, jnp.asarray(action))
            np.testing.assert_allclose(np.asarray(out.obs), obs, atol=1e-6)
            assert float(out.reward) == pytest.approx(reward, rel=1e-5, abs=1e-4)
            assert bool(out.terminated) == terminated and bool(out.truncated) == truncated
            assert int(out.goal) == info["goal"]
            if terminated or truncated:
                episodes += 1
                break
    assert episodes == 6


def test_jax_twin_resets_and_steps_under_vmap():
    world = MultiGoal()
    states, obs = jax.vmap(world.reset)(jax.random.split(jax.random.key(0), 4000))
    assert obs.shape == (4000, 2)
    assert float(jnp.std(obs)) == pytest.approx(0.1, rel=0.05)
    assert abs(float(jnp.mean(obs))) < 0.01
    actions = jnp.tile(jnp.array([[1.0, 0.0]]), (4000, 1))
    states, out = jax.vmap(world.step)(states, actions)
    np.testing.assert_allclose(np.asarray(out.obs), np.asarray(obs) + [1.0, 0.0], atol=1e-6)


def test_functional_cliff_follows_cliffwalking_v1():
    """Every (state, action) of the functional cliff against gymnasium's own env stepped from there:
    the cliff gives −100 and sends the agent to 36 without ending, the goal 47 ends."""
    world = Cliff(features="rowcol", max_steps=1000)
    step = jax.jit(world.step)
    env = gym.make("CliffWalking-v1").unwrapped
    env.reset(seed=0)
    seen_cliff = False
    for s in range(37):
        for a in range(4):
            env.s = s
            s2, reward, terminated, truncated, _ = env.step(a)
            _, out = step(world.at(s), jnp.int32(a))
            row, col = divmod(int(s2), 12)
            np.testing.assert_allclose(np.asarray(out.obs), [row / 3, col / 11], atol=1e-6)
            assert float(out.reward) == reward and bool(out.terminated) == terminated
            if reward == -100:
                seen_cliff = True
                assert s2 == 36 and not terminated
    assert seen_cliff
    _, out = step(world.at(35), jnp.int32(2))  # down from above the goal
    assert bool(out.terminated) and float(out.reward) == -1


def test_functional_cliff_caps_episodes_and_one_hot_marks_the_cell():
    world = Cliff(features="onehot", max_steps=5)
    state, obs = world.reset(jax.random.key(0))
    assert int(jnp.argmax(obs)) == 36 and float(obs.sum()) == 1
    for t in range(5):
        state, out = world.step(state, jnp.int32(0))  # up, up, then against the wall
        assert bool(out.truncated) == (t == 4)
    assert int(jnp.argmax(out.obs)) == 0
