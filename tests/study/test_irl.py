"""Maximum causal entropy IRL recovers a reward whose soft-optimal policy is the demonstrator's,
and agrees with a short independent implementation written here (the `imitation` library's MCE
IRL needs torch and stable-baselines3, which this project does not install)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.policy import softmax_policy
from rlinf.study import irl

GAMMA = 0.95
KL_BOUND = 0.01
"""Mean KL (nats, weighted by the demonstrations' state visits) allowed between the
demonstrator's policy and the recovered reward's (measured: about 0.002 on the cliff)."""
MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]])  # CliffWalking's up, right, down, left


def soft_demos(mdp, beta: float, episodes: int, seed: int) -> tuple[np.ndarray, demos.Demos]:
    pi = softmax_policy(solve(mdp, "soft", beta=beta, gamma=GAMMA).q)
    return pi, demos.check(mdp, demos.sample(mdp, pi, episodes=episodes, max_steps=200, seed=seed))


# ---- the independent implementation: its own model of the deterministic cliff, soft VI, likelihood


def cliff_model():
    """Dense next state, entered cell and end flag of CliffWalking, from its rules."""
    nxt, entered, ends = (np.zeros((48, 4), dtype=int) for _ in range(3))
    for s in range(48):
        for a, (dr, dc) in enumerate(MOVES):
            r, c = divmod(s, 12)
            cell = min(max(r + dr, 0), 3) * 12 + min(max(c + dc, 0), 11)
            entered[s, a] = cell
            cliff = 37 <= cell <= 46
            nxt[s, a] = 36 if cliff else cell
            ends[s, a] = cell == 47
    return nxt, entered, ends


def independent_loglik(cell_reward: np.ndarray, counts: np.ndarray) -> float:
    nxt, entered, ends = cliff_model()
    v = np.zeros(48)
    for _ in range(5000):
        q = cell_reward[entered] + GAMMA * np.where(ends, 0.0, v[nxt])
        new = np.log(np.exp(q - q.max(1, keepdims=True)).sum(1)) + q.max(1)
        new[47] = 0.0
        if np.max(np.abs(new - v)) < 1e-13:
            break
        v = new
    log_pi = q - new[:, None]
    return float(np.sum(counts * log_pi))


def test_the_gradient_is_the_slope_of_an_independent_likelihood(cliff_mdp):
    _, d = soft_demos(cliff_mdp, 2.0, 30, seed=1)
    counts = d.counts(48, 4)
    obj = irl._Objective(cliff_mdp, d, "cells", GAMMA, l2=0.0)
    theta = np.random.default_rng(0).normal(-1.0, 0.5, 48)
    value, grad, _ = obj.value(theta)
    assert value == pytest.approx(independent_loglik(theta, counts), rel=1e-9)  # solve stops at 1e-10·|V|
    h = 1e-5
    for cell in (0, 24, 25, 35, 40, 47):  # floor, the row by the cliff, a cliff cell, the goal
        up, down = theta.copy(), theta.copy()
        up[cell] += h
        down[cell] -= h
        slope = (independent_loglik(up, counts) - independent_loglik(down, counts)) / (2 * h)
        assert grad[cell] == pytest.approx(slope, rel=1e-4, abs=1e-4)


def test_the_kind_reward_matches_an_independent_newton_fit(cliff_mdp):
    _, d = soft_demos(cliff_mdp, 2.0, 100, seed=2)
    counts = d.counts(48, 4)
    kinds = np.zeros(48, dtype=int)
    kinds[37:47], kinds[47] = 1, 2
    l2 = 0.01

    @functools.cache  # a point the differences reach twice (w itself, H's mirrored entries) is solved once
    def at(point: tuple[float, ...]) -> float:
        w = np.array(point)
        return independent_loglik(w[kinds], counts) - l2 / 2 * w @ w

    def objective(w):
        return at(tuple(w.tolist()))

    w, h = np.zeros(3), 1e-4
    for _ in range(60):  # damped Newton steps on finite differences (no cliff entries: not concave far out)
        grad = np.array([(objective(w + h * e) - objective(w - h * e)) / (2 * h) for e in np.eye(3)])
        hess = np.array(
            [
                [
                    (
                        objective(w + h * (e + f))
                        - objective(w + h * (e - f))
                        - objective(w - h * (e - f))
                        + objective(w - h * (e + f))
                    )
                    / (4 * h * h)
                    for f in np.eye(3)
                ]
                for e in np.eye(3)
            ]
        )
        damping, here = 0.0, objective(w)
        while True:
            step = np.linalg.solve(hess - damping * np.eye(3), -grad)
            if objective(w + step) >= here:
                break
            damping = max(2 * damping, 1.0)
        w = w + step
        if np.max(np.abs(step)) < 1e-7:
            break
    ours = irl.fit(cliff_mdp, d, features="kinds", gamma=GAMMA, l2=l2, tol=1e-8)
    assert ours.converged and ours.feature_names == ("floor", "hazard", "goal")
    np.testing.assert_allclose(ours.theta, w, atol=2e-3)
    assert ours.loglik == pytest.approx(independent_loglik(w[kinds], counts), abs=1e-4)


@pytest.mark.parametrize(("features", "world"), [("cells", "cliff"), ("kinds", "slippery")])
def test_the_recovered_reward_gives_back_the_demonstrators_policy(cliff_mdp, slippery_mdp, features, world):
    mdp = cliff_mdp if world == "cliff" else slippery_mdp
    pi, d = soft_demos(mdp, 2.0, 300, seed=3)
    result = irl.fit(mdp, d, features=features, gamma=GAMMA)
    assert result.converged
    visits = np.bincount(d.state, minlength=mdp.n_states)
    kl = irl.policy_kl(mdp, pi, result.pi, visits)
    assert kl < KL_BOUND
    uniform = irl.policy_kl(mdp, pi, np.full_like(pi, 0.25), visits)
    assert uniform > 20 * kl  # far from a policy that learned nothing
    true_loglik = float(np.sum(d.counts(mdp.n_states, 4) * np.log(pi)))
    # the fit explains the data about as well as the truth (the prior may cost it a little)
    assert result.loglik_per_step >= true_loglik / d.n_steps - 1e-3
    # the cliff is worse than the floor in the recovered reward too
    assert result.reward[list(mdp.grid.hazards)].mean() < result.reward[24:36].mean()


def test_entered_cells_name_the_cliff_cell_a_fall_entered(cliff_mdp, slippery_mdp):
    for mdp in (cliff_mdp, slippery_mdp):
        entered = irl.entered_cells(mdp)
        live = mdp.prob > 0
        fall = live & (mdp.reward == -100)
        assert np.isin(entered[fall], np.arange(37, 47)).all() and (mdp.next_state[fall] == 36).all()
        assert (entered[live & ~fall] == mdp.next_state[live & ~fall]).all()
    _, want, _ = cliff_model()
    np.testing.assert_array_equal(irl.entered_cells(cliff_mdp)[:, :, 0], want)
    reward = irl.true_cell_reward(cliff_mdp)
    assert reward[37:47].tolist() == [-100.0] * 10 and reward[47] == -1 and reward[0] == -1


def test_bad_settings_are_one_line_errors(cliff_mdp):
    _, d = soft_demos(cliff_mdp, 2.0, 2, seed=0)
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\)"):
        irl.fit(cliff_mdp, d, gamma=1.0)
    with pytest.raises(ValueError, match="unknown features"):
        irl.fit(cliff_mdp, d, features="pixels")
