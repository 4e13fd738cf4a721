"""Exact vs variational inference: rollouts agree with exact evaluation; the posterior is optimistic."""

from __future__ import annotations

import pytest

from rlinf.core.exact import evaluate, solve
from rlinf.study.inference import compare, sample_rollouts


def test_rollouts_of_the_hard_policy_on_the_plain_cliff_take_the_shortest_path(cliff_mdp):
    pi = solve(cliff_mdp, "hard").pi
    ro = sample_rollouts(cliff_mdp, pi, 50, seed=1)
    assert ro.success_rate == 1.0 and ro.mean_return == -13.0 and ro.mean_length == 13.0


def test_rollouts_match_the_exact_expectation_on_the_slippery_cliff(slippery_mdp):
    pi = solve(slippery_mdp, "hard").pi
    exact = evaluate(slippery_mdp, pi).expected_return
    ro = sample_rollouts(slippery_mdp, pi, 2000, seed=0, max_steps=2000)
    assert ro.success_rate == 1.0
    assert ro.mean_return == pytest.approx(exact, rel=0.05)


def test_a_capped_rollout_counts_as_not_reaching_the_goal(cliff_mdp):
    pi = solve(cliff_mdp, "hard").pi
    ro = sample_rollouts(cliff_mdp, pi, 10, max_steps=5)
    assert ro.success_rate == 0.0 and ro.mean_length == 5.0


def test_posterior_promises_more_and_delivers_less_under_stochastic_dynamics(slippery_mdp, cliff_mdp):
    res = {r.method: r for r in compare(slippery_mdp, beta=10.0, gamma=0.95, n_rollouts=50)}
    soft, post = res["soft"], res["posterior"]
    assert post.v_start_reward > soft.v_start_reward
    assert post.evaluation.expected_return < soft.evaluation.expected_return
    plain = {r.method: r for r in compare(cliff_mdp, beta=10.0, gamma=0.95, n_rollouts=10)}
    assert plain["posterior"].v_start_reward == pytest.approx(plain["soft"].v_start_reward)
    assert post.v_start_reward == pytest.approx(plain["posterior"].v_start_reward, abs=1e-6)  # it trusts the dice
