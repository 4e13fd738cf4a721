"""The "why β = 1 wanders" curves: exact expected length of the soft-optimal policy against β, for
both terminal conventions, checked against soft value iteration written here over gymnasium's P."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from rlinf.study.sweep import first_beta_within, length_fall, steepest_fall, step_balance, theory_curve


def reference_length(beta: float, gamma: float, v_goal: float) -> float:
    """Soft VI on CliffWalking-v1's P with V(s') = v_goal after a terminating step (0: masked, the
    textbook; log 4: the study's code bootstraps the goal's never-updated row), then the expected
    episode length of softmax(Q) in the real env, by the absorbing chain (I − T)⁻¹."""
    env = gym.make("CliffWalking-v1").unwrapped
    n_s, n_a = env.observation_space.n, env.action_space.n
    v = np.zeros(n_s)
    for _ in range(100_000):
        q = np.zeros((n_s, n_a))
        for s in range(n_s):
            for a in range(n_a):
                for p, s2, r, done in env.P[s][a]:
                    q[s, a] += p * (beta * r + gamma * (v_goal if done else v[s2]))
        top = q.max(axis=1)
        new = top + np.log(np.exp(q - top[:, None]).sum(axis=1))
        if np.max(np.abs(new - v)) < 1e-12 * max(1.0, np.abs(new).max()):
            v = new
            break
        v = new
    pi = np.exp(q - v[:, None])
    t = np.zeros((n_s, n_s))
    for s in range(n_s):
        for a in range(n_a):
            for p, s2, _, done in env.P[s][a]:
                if not done:
                    t[s, s2] += pi[s, a] * p
    start = int(np.argmax(env.initial_state_distrib))
    live = [s for s in range(n_s) if s != 47]  # the goal is only ever entered by a terminating step
    visits = np.linalg.solve((np.eye(len(live)) - t[np.ix_(live, live)]).T, np.eye(len(live))[live.index(start)])
    return float(visits.sum())


@pytest.mark.parametrize("as_printed, v_goal", [(False, 0.0), (True, math.log(4))])
def test_expected_length_matches_soft_value_iteration_written_here(as_printed, v_goal):
    betas = [1.0, 2.0, 10.0]
    curve = theory_curve("CliffWalking-v1", betas, 0.95, as_printed=as_printed)
    for beta, got in zip(betas, curve["expected_length"]):
        assert got == pytest.approx(reference_length(beta, 0.95, v_goal), rel=1e-5)


def test_the_exact_length_has_no_jump_at_the_heuristic_beta(cliff_mdp):
    """The heuristic says walking pays below log 4 ≈ 1.386; the exact policy ends at every β and
    its length falls steadily through log 4, for both conventions."""
    betas = np.geomspace(0.5, 4.0, 19)
    ln4 = step_balance(cliff_mdp).threshold_beta
    assert ln4 == pytest.approx(math.log(4))
    for as_printed in (False, True):
        length = theory_curve(cliff_mdp, betas, 0.95, as_printed=as_printed)["expected_length"]
        assert np.all(np.isfinite(length)) and np.all(np.diff(length) < 0)
        ratios = length[:-1] / length[1:]
        around = np.flatnonzero((betas[:-1] < ln4) & (betas[1:] > ln4))[0]
        assert ratios[around] < ratios.max()  # the steepest fall is not where the heuristic puts it


def test_the_studys_terminal_bonus_shortens_small_beta_episodes(cliff_mdp):
    textbook = theory_curve(cliff_mdp, [1.0], 0.95)["expected_length"][0]
    printed = theory_curve(cliff_mdp, [1.0], 0.95, as_printed=True)["expected_length"][0]
    assert printed < textbook  # log 4 waiting at the goal makes the goal worth reaching


def test_steepest_fall_finds_the_largest_ratio_between_neighbours():
    assert steepest_fall([3.0, 1.0, 2.0, 4.0], [10.0, 1000.0, 50.0, 9.0]) == (1.0, 2.0, 20.0)
    lo, hi, factor = steepest_fall([1.0, 2.0], [np.nan, 3.0])
    assert math.isnan(lo) and math.isnan(hi) and math.isnan(factor)


def test_first_beta_within_twice_the_shortest_path():
    assert first_beta_within([3.0, 1.0, 10.0], [20.0, 5000.0, 13.5], 13.0) == 3.0
    assert first_beta_within([1.0, 2.0], [np.nan, 100.0], 13.0) is None


def test_length_fall_reads_a_curve_against_the_heuristic_beta():
    rows = {"beta": np.array([0.5, 1.0, 2.0, 4.0]), "expected_length": np.array([np.inf, 900.0, 30.0, 13.0])}
    f = length_fall(rows, heuristic_beta=1.386)
    assert (f.n_betas, f.ends_at, f.last, f.below_heuristic) == (4, 3, 13.0, 900.0)
    assert (f.lo, f.hi, f.factor) == (1.0, 2.0, 30.0)
    assert length_fall(rows, heuristic_beta=0.1).below_heuristic is None  # no grid β below it
