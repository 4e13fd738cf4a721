"""Demonstration steps checked against their world, and sampled from a policy."""

from __future__ import annotations

import numpy as np
import pytest

from rlinf.core import demos
from rlinf.core.demos import DemoError
from rlinf.study.rationality import greedy_policy

PATH = [[36, 0, -1, 24]] + [[24 + i, 1, -1, 25 + i] for i in range(11)] + [[35, 2, -1, 47]]


def table(steps, episode=0, t=None):
    d = demos.from_steps(steps)
    out = d.table()
    out["episode"] = np.full(d.n_steps, episode)
    if t is not None:
        out["t"] = np.asarray(t)
    return out


def test_standing_states_leave_out_the_cliff_and_the_goal(cliff_mdp, slippery_mdp):
    for mdp in (cliff_mdp, slippery_mdp):
        standing = demos.standing_states(mdp)
        assert standing.sum() == 37 and not standing[37:48].any() and standing[36]


def test_an_episode_must_stop_at_the_goal_and_count_t_once(cliff_mdp):
    on = table(PATH + [[47, 0, -1, 35]])
    with pytest.raises(DemoError, match="never be in state 47"):
        demos.check(cliff_mdp, demos.Demos.from_table(on))
    two = {k: np.concatenate([v, v]) for k, v in table(PATH[:2]).items()}
    with pytest.raises(DemoError, match="t is 0, expected 1"):  # the same (episode, t) twice
        demos.check(cliff_mdp, demos.Demos.from_table(two))
    with pytest.raises(DemoError, match="more than 5 steps"):
        demos.check(cliff_mdp, demos.from_steps(PATH), max_episode_steps=5)
    assert demos.check(cliff_mdp, demos.from_steps(PATH)).n_steps == 13


def test_a_file_in_any_order_is_sorted_by_set_episode_and_step(cliff_mdp):
    steps = {k: v[::-1] for k, v in table(PATH).items()}
    d = demos.check(cliff_mdp, demos.Demos.from_table(steps))
    assert d.t.tolist() == list(range(13)) and d.state.tolist()[:2] == [36, 24]


def test_sampled_episodes_follow_the_policy_and_the_world(cliff_mdp, slippery_mdp):
    for mdp in (cliff_mdp, slippery_mdp):
        pi = 0.6 * greedy_policy(mdp.env_id, 0.95, "split") + 0.1
        d = demos.check(mdp, demos.sample(mdp, pi, episodes=400, max_steps=60, seed=5))
        counts = d.counts(mdp.n_states, mdp.n_actions)
        at_start = counts[36] / counts[36].sum()
        np.testing.assert_allclose(at_start, pi[36], atol=0.03)
        assert d.n_episodes == 400 and np.bincount(d.episode_keys()).max() <= 60
