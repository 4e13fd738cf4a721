"""The multi-goal rollouts without holding them: rlinf.study.multigoal.count_rollouts and the goals
CSV rebuilt from the rollouts' seed give, draw for draw, what one simulation of every episode at
once gives (written out here as a reference: one ``rng.random(n)`` per draw over all running
episodes, in row order), whatever the block size, and the result keeps counts, not episodes."""

from __future__ import annotations

import numpy as np
import pytest

from rlinf.core.envs import goal_index
from rlinf.core.mdp import TabularMDP
from rlinf.study import multigoal
from rlinf.study.goals import GOALS_COLUMNS, goals_experiment, rollout_seed
from rlinf.study.multigoal import (
    AGENTS,
    NONE,
    OUTCOMES,
    MultiGoalConfig,
    count_rollouts,
    rollouts,
    variant_mdp,
)


def reference_rollouts(mdp: TabularMDP, pi: np.ndarray, n: int, seed: int, cap: int):
    """Every episode simulated at once, as whole int64/float64 arrays: goal, return, length [n_seeds * n]."""
    goal_of = np.full(mdp.n_states, -1)
    for s in mdp.grid.goals:
        goal_of[s] = goal_index(s, mdp.grid.shape[0])
    rng = np.random.default_rng(seed)
    pi_cum = np.cumsum(pi / pi.sum(axis=2, keepdims=True), axis=2)
    pi_cum[..., -1] = 1.0
    seeds = np.repeat(np.arange(pi.shape[0]), n)
    s = np.searchsorted(mdp.start_cumulative, rng.random(seeds.size), side="right")
    alive = np.ones(seeds.size, dtype=bool)
    ret, length, goal = np.zeros(seeds.size), np.zeros(seeds.size, dtype=np.int64), np.full(seeds.size, NONE)

    def draw(cum):
        return np.minimum((rng.random(cum.shape[0])[:, None] >= cum).sum(axis=1), cum.shape[1] - 1)

    for _ in range(cap):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        a = draw(pi_cum[seeds[idx], s[idx]])
        k = draw(mdp.prob_cumulative[s[idx], a])
        s2, done = mdp.next_state[s[idx], a, k], mdp.terminated[s[idx], a, k]
        ret[idx] += mdp.reward[s[idx], a, k]
        length[idx] += 1
        goal[idx[done]] = np.where(goal_of[s2[done]] >= 0, goal_of[s2[done]], NONE)
        s[idx] = s2
        alive[idx[done]] = False
    return goal, ret, length


@pytest.fixture(scope="module")
def world():
    """A one-goal variant and three random policies with a short cap: every outcome, "none" included."""
    mdp = variant_mdp("east")
    pi = np.random.default_rng(4).random((3, mdp.n_states, mdp.n_actions)) + 0.1
    return mdp, pi


@pytest.mark.parametrize("block", [1, 7, 1 << 16])
def test_rollouts_and_counts_are_the_reference_draw_for_draw_at_any_block_size(world, monkeypatch, block):
    mdp, pi = world
    monkeypatch.setattr(multigoal, "SIM_BLOCK", block)
    goal, ret, length = reference_rollouts(mdp, pi, 400, seed=11, cap=9)
    assert {int(g) for g in goal} == set(range(len(OUTCOMES)))  # every goal reached, some cut at the cap
    r = rollouts(mdp, pi, 400, seed=11, max_steps=9)
    np.testing.assert_array_equal(r.goal.ravel(), goal)
    np.testing.assert_array_equal(r.returns.ravel(), ret)  # bit for bit, not approximately
    np.testing.assert_array_equal(r.lengths.ravel(), length)
    c = count_rollouts(mdp, pi, 400, seed=11, max_steps=9)
    np.testing.assert_array_equal(c.counts, r.counts())
    assert c.steps == int(length.sum()) and c.mean_length() == float(length.mean())


def test_the_result_keeps_counts_and_its_csv_is_the_same_rollouts_sampled_again():
    config = MultiGoalConfig(seeds=3, pretrain_episodes=100, n_rollouts=50, beta=0.5)
    r = goals_experiment(config)
    table = r.table()
    cap = r.pretrained.mdp.max_episode_steps
    for i, agent in enumerate(AGENTS):
        assert r.sampled[agent].counts.shape == (config.seeds, len(OUTCOMES))  # no per-rollout array kept
        goal, ret, length = reference_rollouts(
            r.pretrained.mdp, r.pretrained.policy(agent), config.n_rollouts, rollout_seed(config, agent), cap
        )
        rows = slice(i * goal.size, (i + 1) * goal.size)
        assert list(table["goal"][rows]) == [OUTCOMES[g] for g in goal]
        np.testing.assert_array_equal(table["return"][rows], ret)
        np.testing.assert_array_equal(table["length"][rows], length)
        counts = np.stack([np.bincount(g, minlength=len(OUTCOMES)) for g in goal.reshape(config.seeds, -1)])
        np.testing.assert_array_equal(r.counts(agent), counts)
        assert r.summary()[agent]["mean_length"] == float(length.mean())
    assert list(table) == list(GOALS_COLUMNS)
