"""Exact solvers: value iteration, soft VI and the exact posterior, and exact policy evaluation,
checked against closed forms, against each other (the study's §3) and against gymnasium rollouts."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.exact import METHODS, SolverError, evaluate, evaluate_capped, solve
from rlinf.core.mdp import TabularMDP, compile_env

UP, RIGHT, DOWN, LEFT = range(4)
START = 36


def deterministic_policy(n_states: int, actions: dict[int, int], default: int) -> np.ndarray:
    pi = np.zeros((n_states, 4))
    pi[:, default] = 1.0
    for s, a in actions.items():
        pi[s] = 0.0
        pi[s, a] = 1.0
    return pi


def live(mdp: TabularMDP) -> np.ndarray:
    return ~mdp.terminal & ~mdp.grid.unreachable


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.95, 0.99, 1.0])
def test_value_iteration_on_the_cliff_is_the_13_step_path(cliff_mdp, gamma):
    sol = solve(cliff_mdp, "hard", gamma=gamma)
    expected = -13.0 if gamma == 1 else -(1 - gamma**13) / (1 - gamma)
    assert sol.v_start(cliff_mdp) == pytest.approx(expected, rel=1e-9)
    ev = evaluate(cliff_mdp, sol.pi)
    assert ev.expected_return == pytest.approx(-13.0, abs=1e-9)
    assert ev.expected_length == pytest.approx(13.0, abs=1e-9)
    # the greedy walk: up, eleven times right along the cliff's edge, down into the goal
    s, path = START, []
    for _ in range(13):
        a = int(np.argmax(sol.pi[s]))
        path.append(a)
        s = int(cliff_mdp.next_state[s, a, 0])
    assert path == [UP] + [RIGHT] * 11 + [DOWN] and s == 47
    assert sol.v[47] == 0.0 and (sol.q[47] == 0.0).all()


def test_value_iteration_on_frozen_lake_and_multigoal_known_values():
    lake = compile_env("FrozenLake-v1")
    sol = solve(lake, "hard", gamma=1.0, tol=1e-13)
    assert sol.v_start(lake) == pytest.approx(14 / 17, abs=1e-8)  # the known optimum, no step limit
    assert evaluate(lake, sol.pi).expected_return == pytest.approx(14 / 17, abs=1e-8)
    multi = compile_env("rlinf/MultiGoal-v0")
    assert solve(multi, "hard", gamma=0.95).v_start(multi) == pytest.approx(-1 - 0.95 - 0.95**2 + 0.95**3 * 10)


@pytest.mark.parametrize("beta", [0.5, 1.0, 10.0])
def test_soft_equals_posterior_on_deterministic_dynamics(cliff_mdp, beta):
    soft = solve(cliff_mdp, "soft", beta=beta, gamma=0.95)
    posterior = solve(cliff_mdp, "posterior", beta=beta, gamma=0.95)
    np.testing.assert_allclose(soft.q, posterior.q, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(soft.pi, posterior.pi, atol=1e-12)


@pytest.mark.parametrize("beta", [1.0, 10.0])
def test_posterior_is_optimistic_on_the_slippery_cliff(slippery_mdp, beta):
    """log E exp ≥ E log (Jensen): the exact posterior also 'chooses' where the ice sends it."""
    soft = solve(slippery_mdp, "soft", beta=beta, gamma=0.95)
    posterior = solve(slippery_mdp, "posterior", beta=beta, gamma=0.95)
    ok = live(slippery_mdp)
    assert np.abs(soft.q - posterior.q)[ok].max() > 1.0
    assert (posterior.v >= soft.v - 1e-9).all()
    assert (posterior.q[ok] >= soft.q[ok] - 1e-9).all()
    assert posterior.v_start(slippery_mdp) > soft.v_start(slippery_mdp) + 1.0


def test_soft_tends_to_hard_as_beta_grows(cliff_mdp, slippery_mdp):
    for mdp in (cliff_mdp, slippery_mdp):
        hard = solve(mdp, "hard", gamma=0.95)
        ok = live(mdp)
        errors = []
        for beta in (1.0, 10.0, 100.0, 1000.0):
            soft = solve(mdp, "soft", beta=beta, gamma=0.95)
            errors.append(np.abs(soft.q / beta - hard.q)[ok].max())
        assert all(a > b for a, b in zip(errors, errors[1:])), errors
        assert errors[-1] < 0.01
        np.testing.assert_allclose(soft.pi[START], hard.pi[START], atol=1e-6)


@pytest.mark.parametrize(
    "env_id", ["CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "rlinf/MultiGoal-v0", "Taxi-v4"]
)
@pytest.mark.parametrize("method", METHODS)
def test_policies_are_distributions_and_values_finite(env_id, method):
    mdp = compile_env(env_id)
    for beta in (1e-3, 1.0, 1e4):
        sol = solve(mdp, method, beta=beta, gamma=0.9)
        assert np.isfinite(sol.q).all() and np.isfinite(sol.v).all()
        assert (sol.pi >= 0).all()
        np.testing.assert_allclose(sol.pi.sum(axis=1), 1.0, atol=1e-12)
        assert (sol.v[mdp.terminal] == 0).all()
        if method == "hard":
            break


def test_evaluate_is_none_for_a_policy_that_never_ends(cliff_mdp):
    always_up = deterministic_policy(48, {}, UP)  # 36 -> 24 -> 12 -> 0, then bumps the top wall
    ev = evaluate(cliff_mdp, always_up)
    assert ev.expected_return is None and ev.expected_length is None
    shuttle = deterministic_policy(48, {24: RIGHT, 25: LEFT}, UP)  # 36 -> 24 <-> 25 for ever
    assert evaluate(cliff_mdp, shuttle).expected_return is None
    half = deterministic_policy(48, {s: RIGHT for s in range(25, 35)} | {35: DOWN}, UP)
    half[24] = [0.5, 0.5, 0, 0]  # half the time up into the top row's endless bumping
    assert evaluate(cliff_mdp, half).expected_length is None
    half[24] = [0.0, 1.0, 0, 0]
    ev = evaluate(cliff_mdp, half)
    assert ev.expected_return == pytest.approx(-13.0) and ev.expected_length == pytest.approx(13.0)


def test_evaluate_uniform_policy_ends_with_probability_one(cliff_mdp):
    ev = evaluate(cliff_mdp, np.full((48, 4), 0.25))
    assert ev.expected_length is not None and ev.expected_length > 100
    assert ev.expected_return < -ev.expected_length  # the falls cost more than -1 a step
    assert ev.mean_entropy == pytest.approx(math.log(4))


def rollouts(
    env_id: str, pi: np.ndarray, episodes: int, seed: int, cap: int = 20_000, cut_ok: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Undiscounted returns and lengths of ``pi`` on gymnasium's real env (cut after ``cap``
    steps only with ``cut_ok``)."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    cum = np.cumsum(pi, axis=1)
    cum[:, -1] = 1.0
    returns, lengths = np.zeros(episodes), np.zeros(episodes)
    s, _ = env.reset(seed=seed)
    for e in range(episodes):
        if e:
            s, _ = env.reset()
        total, t, done = 0.0, 0, False
        while not done and t < cap:
            a = int(np.searchsorted(cum[s], rng.random(), side="right"))
            s, r, terminated, truncated, _ = env.step(a)
            total, t, done = total + r, t + 1, terminated or truncated
        assert done or cut_ok, "rollout hit the cap"
        returns[e], lengths[e] = total, t
    return returns, lengths


@pytest.mark.parametrize(("env_id", "episodes"), [("CliffWalking-v1", 400), ("CliffWalkingSlippery-v1", 1200)])
def test_evaluate_agrees_with_gymnasium_rollouts(env_id, episodes):
    mdp = compile_env(env_id)
    sol = solve(mdp, "soft", beta=10.0, gamma=0.95)
    ev = evaluate(mdp, sol.pi)
    returns, lengths = rollouts(env_id, sol.pi, episodes, seed=3)
    for exact, sample in ((ev.expected_return, returns), (ev.expected_length, lengths)):
        se = sample.std(ddof=1) / math.sqrt(len(sample))
        assert abs(sample.mean() - exact) <= 4 * se + 0.05, (exact, sample.mean(), se)


def test_soft_backup_with_gamma_one_diverges_with_a_clear_error(cliff_mdp):
    """At β = 1 the ln 4 of entropy a step outweighs the -1 step cost: V grows without bound."""
    with pytest.raises(SolverError) as info:
        solve(cliff_mdp, "soft", beta=1.0, gamma=1.0, max_iter=20_000)
    message = str(info.value)
    assert "gamma" in message and "\n" not in message


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"method": "greedy"}, "method"),
        ({"beta": 0.0}, "beta"),
        ({"beta": -1.0}, "beta"),
        ({"beta": math.inf}, "beta"),
        ({"beta": math.nan}, "beta"),
        ({"gamma": 1.5}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"gamma": math.nan}, "gamma"),
    ],
)
def test_solve_rejects_bad_arguments(cliff_mdp, kwargs, word):
    with pytest.raises(ValueError, match=word):
        solve(cliff_mdp, **kwargs)


def test_a_capped_evaluation_cuts_the_13_step_path_exactly(cliff_mdp):
    best = solve(cliff_mdp, "hard", gamma=0.95).pi
    short, enough = evaluate_capped(cliff_mdp, best, 12), evaluate_capped(cliff_mdp, best, 13)
    assert (short.expected_return, short.expected_length, short.p_cut) == (-12.0, 12.0, 1.0)
    assert (enough.expected_return, enough.expected_length, enough.p_cut) == (-13.0, 13.0, 0.0)
    uniform = np.full((48, 4), 0.25)
    far, ev = evaluate_capped(cliff_mdp, uniform, 100_000), evaluate(cliff_mdp, uniform)
    assert far.p_cut < 1e-6  # about 6,450 steps expected: the cap leaves a sliver
    assert far.expected_return == pytest.approx(ev.expected_return, rel=1e-5)
    assert far.expected_length == pytest.approx(ev.expected_length, rel=1e-5)
    with pytest.raises(ValueError, match="cap must be in 1..100,000"):
        evaluate_capped(cliff_mdp, uniform, 0)


def test_a_capped_evaluation_agrees_with_gymnasium_rollouts_cut_at_the_cap():
    mdp = compile_env("CliffWalking-v1")
    soft = solve(mdp, "soft", beta=3.0, gamma=0.95).pi  # 18 steps expected, often more than 20
    exact = evaluate_capped(mdp, soft, 20)
    assert 0.1 < exact.p_cut < 0.5  # the cap matters for this policy
    returns, lengths = rollouts("CliffWalking-v1", soft, 800, seed=5, cap=20, cut_ok=True)
    # an episode of length 20 was cut or ended on its 20th step: still going after 19 steps
    for value, sample in (
        (exact.expected_return, returns),
        (exact.expected_length, lengths),
        (evaluate_capped(mdp, soft, 19).p_cut, lengths == 20),
    ):
        sample = np.asarray(sample, dtype=float)
        se = sample.std(ddof=1) / math.sqrt(len(sample))
        assert abs(sample.mean() - value) <= 4 * se, (value, sample.mean(), se)
