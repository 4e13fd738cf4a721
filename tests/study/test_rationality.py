"""The β and ε-greedy fits recover what was planted: the 95% interval covers a known β, ε̂ is
the likelihood's maximum, and the verdict names the model the play was sampled from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.policy import softmax_policy
from rlinf.study import rationality as R

GAMMA = 0.95
SETS = 50
EPISODES = 10
CAP = 40


def soft_pi(mdp, beta: float) -> np.ndarray:
    return softmax_policy(solve(mdp, "soft", beta=beta, gamma=GAMMA).q)


def eps_pi(mdp, eps: float) -> np.ndarray:
    return (1 - eps) * R.greedy_policy(mdp.env_id, GAMMA, "split") + eps / mdp.n_actions


def set_counts(mdp, d: demos.Demos, per_set: int) -> np.ndarray:
    counts = np.zeros((d.episode.max() // per_set + 1, mdp.n_states, mdp.n_actions), dtype=np.int64)
    np.add.at(counts, (d.episode // per_set, d.state, d.action), 1)
    return counts


@pytest.mark.parametrize("beta", [0.5, 2.0, 10.0])
def test_the_95_interval_covers_the_true_beta_in_at_least_90_percent_of_50_sets(cliff_mdp, beta):
    d = demos.sample(cliff_mdp, soft_pi(cliff_mdp, beta), episodes=SETS * EPISODES, max_steps=CAP, seed=2026)
    counts = set_counts(cliff_mdp, d, EPISODES)
    assert len(counts) == SETS
    fits = R.fit_betas(R.beta_profile(cliff_mdp.env_id, GAMMA), counts)
    covered = sum(f.beta_low <= beta <= f.beta_high for f in fits)
    assert covered >= 45, f"{covered}/50 intervals cover beta = {beta}"
    assert all(f.beta_low <= f.beta <= f.beta_high for f in fits)
    if beta == 2.0:  # the data pin beta down: intervals are narrow, not the whole range
        assert np.median([f.beta_high / f.beta_low for f in fits]) < 1.5


def test_the_interpolated_profile_is_the_exact_likelihood_between_grid_points(cliff_mdp):
    d = demos.sample(cliff_mdp, soft_pi(cliff_mdp, 2.0), episodes=10, max_steps=CAP, seed=1)
    counts = d.counts(cliff_mdp.n_states, cliff_mdp.n_actions)
    profile = R.beta_profile(cliff_mdp.env_id, GAMMA)
    fit = R.fit_beta(profile, counts)
    for beta in (fit.beta * 0.97, fit.beta * 1.011, 0.3, 7.7):
        exact = profile.loglik(counts, beta)
        assert np.interp(math.log(beta), fit.log_beta, fit.profile) == pytest.approx(exact, abs=0.01)
    assert fit.loglik == pytest.approx(profile.loglik(counts, fit.beta), abs=0.01)
    at_ends = [profile.loglik(counts, b) for b in (fit.beta_low, fit.beta_high)]
    assert at_ends == pytest.approx([fit.loglik - R.CHI2_95 / 2] * 2, abs=0.02)


def test_play_that_never_strays_has_an_interval_open_at_the_top(cliff_mdp):
    path = demos.sample(cliff_mdp, R.greedy_policy(cliff_mdp.env_id, GAMMA, "first"), episodes=3, max_steps=50, seed=0)
    fit = R.fit_beta(R.beta_profile(cliff_mdp.env_id, GAMMA), path.counts(48, 4))
    assert fit.high_open and not fit.low_open and fit.beta_high == pytest.approx(10000)


def test_eps_hat_maximises_the_likelihood_and_recovers_the_planted_eps(cliff_mdp):
    d = demos.sample(cliff_mdp, eps_pi(cliff_mdp, 0.3), episodes=200, max_steps=200, seed=4)
    counts = d.counts(48, 4)
    greedy = R.greedy_policy(cliff_mdp.env_id, GAMMA, "split")
    fit = R.fit_eps(greedy, counts, "split")
    grid = np.linspace(0, 1, 20001)
    brute = grid[np.argmax(R.eps_loglik(greedy, counts, grid))]
    assert fit.eps == pytest.approx(brute, abs=1e-4)
    assert fit.eps == pytest.approx(0.3, abs=0.03)
    optimal = demos.sample(cliff_mdp, greedy, episodes=2, max_steps=50, seed=0).counts(48, 4)
    assert R.fit_eps(greedy, optimal, "split").eps == 0.0  # nothing but greedy moves: ε̂ = 0


def test_ties_split_and_first_differ_where_hard_q_ties(cliff_mdp):
    split = R.greedy_policy(cliff_mdp.env_id, GAMMA, "split")
    first = R.greedy_policy(cliff_mdp.env_id, GAMMA, "first")
    tied = (split > 0).sum(axis=1) > 1
    assert tied[0] and not tied[36]  # top-left corner: right and down tie; the start: only up
    assert split[0].tolist() == [0.0, 0.5, 0.5, 0.0] and first[0].tolist() == [0.0, 1.0, 0.0, 0.0]


@pytest.mark.parametrize(("source", "winner"), [("soft", "soft"), ("eps", "eps-greedy")])
def test_the_verdict_names_the_model_the_play_came_from(cliff_mdp, source, winner):
    pi = soft_pi(cliff_mdp, 3.0) if source == "soft" else eps_pi(cliff_mdp, 0.2)
    d = demos.check(cliff_mdp, demos.sample(cliff_mdp, pi, episodes=40, max_steps=200, seed=7))
    c = R.compare(cliff_mdp, d, GAMMA)
    assert c.winner() == winner and c.replication.word == f"robust-{winner}"
    assert [b.seeds for b in c.replication.blocks] == [list(range(20)), list(range(20, 40))]
    assert all(b.p < 0.05 for b in c.replication.blocks)
    better = c.soft.loglik_per_step > c.eps["split"].loglik_per_step
    assert better == (winner == "soft")
    text = c.verdict()
    assert f"β̂ = {c.soft.beta:.3g}" in text and f"{c.soft.loglik_per_step:.4f}" in text
    assert ("does not support" in text) == (winner == "eps-greedy")


def test_too_little_play_gives_no_verdict(cliff_mdp):
    d = demos.sample(cliff_mdp, soft_pi(cliff_mdp, 3.0), episodes=1, max_steps=200, seed=7)
    c = R.compare(cliff_mdp, d, GAMMA)
    assert c.replication.blocks == [] and c.winner() == "too-few" and "no verdict" in c.verdict()
    few = R.compare(cliff_mdp, demos.sample(cliff_mdp, soft_pi(cliff_mdp, 3.0), episodes=8, max_steps=200, seed=7))
    assert few.winner() == "too-few"  # 4 episodes a half cannot reach p < 0.05


def test_beta_hat_is_the_argmax_and_a_flat_top_is_an_interval(cliff_mdp):
    """β̂ is where the exact likelihood peaks (scipy's bounded search over log β, written here), not
    the largest β near the peak; play that never strays has a flat top, stated as an interval."""
    from scipy.optimize import minimize_scalar

    profile = R.beta_profile(cliff_mdp.env_id, GAMMA)
    d = demos.sample(cliff_mdp, soft_pi(cliff_mdp, 0.5), episodes=12, max_steps=CAP, seed=7)
    counts = d.counts(48, 4)
    fit = R.fit_beta(profile, counts)
    best = minimize_scalar(
        lambda lb: -profile.loglik(counts, math.exp(lb)), bounds=(math.log(0.05), math.log(20)), method="bounded",
        options={"xatol": 1e-6},
    )  # fmt: skip
    assert fit.loglik == pytest.approx(-best.fun, abs=2e-3)
    assert abs(math.log(fit.beta) - best.x) < 0.02 and not fit.flat and fit.flat_words() == ""
    path = demos.sample(cliff_mdp, R.greedy_policy(cliff_mdp.env_id, GAMMA, "first"), episodes=3, max_steps=50, seed=0)
    top = R.fit_beta(profile, path.counts(48, 4))
    assert top.flat and top.flat_high == pytest.approx(10000) and top.flat_low <= top.beta <= top.flat_high
    peak = profile.loglik(path.counts(48, 4), 10000.0)
    for beta in (top.flat_low * 1.02, math.sqrt(top.flat_low * 10000)):
        assert profile.loglik(path.counts(48, 4), beta) >= peak - R.FLAT_TOLERANCE - 1e-7
    assert profile.loglik(path.counts(48, 4), top.flat_low * 0.8) < peak - R.FLAT_TOLERANCE
    assert top.flat_words().startswith(f"any β in [{top.flat_low:.3g}, 1e+04] fits equally")
