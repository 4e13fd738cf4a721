"""The training kernels: what they learn, the exact edges (termination vs truncation, ε, β range),
and chunked / multi-seed training reproducing one long single-seed call bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.core.config import ALGOS, TrainConfig
from rlinf.core.envs import GridWorldEnv
from rlinf.core.exact import solve
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.policy import greedy_policy, softmax_policy
from rlinf.core.training import train

START, GOAL = 36, 47
ROW_ABOVE_CLIFF = set(range(25, 35))


def hyper(algo: str, **kw) -> Hyper:
    values = dict(alpha=0.5, gamma=0.95, beta=1.0, eps_start=0.9, eps_end=0.1, eps_decay=0.001, max_steps=200)
    values.update(kw)
    return Hyper(algo=algo, **values)


def learn(mdp: TabularMDP, h: Hyper, seeds: list[int], episodes: int) -> tuple[AgentState, ChunkResult]:
    state = AgentState.fresh(mdp, seeds)
    return state, train_chunk(mdp, state, h, episodes)


def greedy_path(mdp: TabularMDP, q: np.ndarray, start: int = START, cap: int = 60) -> list[int]:
    """States the greedy policy of a deterministic world walks through, start first."""
    path, s = [start], start
    for _ in range(cap):
        a = int(np.argmax(q[s]))
        if mdp.terminated[s, a, 0]:
            return path
        s = int(mdp.next_state[s, a, 0])
        path.append(s)
    return path


def live_states(mdp: TabularMDP) -> np.ndarray:
    return ~mdp.terminal & ~mdp.grid.unreachable


# -- what the learners converge to --------------------------------------------------------------

SMALL_CLIFF = ("......", "......", "SCCCCG")
"""A 3x6 cliff world: uniform behaviour visits every cell thousands of times in a few episodes."""


@pytest.mark.slow
def test_q_learning_reaches_value_iteration_on_a_small_world():
    mdp = compile_env(GridWorldEnv(layout=SMALL_CLIFF))
    ref = solve(mdp, "hard", gamma=0.9)
    state, _ = learn(mdp, hyper("q", alpha=0.5, gamma=0.9, eps_start=1.0, eps_end=1.0, max_steps=50), [0], 1500)
    live = live_states(mdp)
    assert state.visits[0][live].min() > 100
    np.testing.assert_allclose(state.q[0][live], ref.q[live], atol=1e-9)
    np.testing.assert_array_equal(greedy_policy(state.q[0])[live], ref.pi[live])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_q_learning_on_the_cliff_learns_the_optimal_path(cliff_mdp, seed):
    """The study's experiment (α 0.8, γ 0.95, ε 0.9 → 0.1): Q* on the states it visits often."""
    ref = solve(cliff_mdp, "hard", gamma=0.95)
    state, _ = learn(cliff_mdp, hyper("q", alpha=0.8, max_steps=10_000), [seed], 1000)
    q = state.q[0]
    path = greedy_path(cliff_mdp, q)
    assert len(path) == 13 and ROW_ABOVE_CLIFF <= set(path)
    for s in path:
        a = int(np.argmax(q[s]))
        assert ref.q[s, a] == ref.q[s].max()
        assert q[s, a] == pytest.approx(ref.q[s, a], abs=1e-9)
    often = state.visits[0] > 200
    assert often.sum() >= 20
    np.testing.assert_allclose(q.max(axis=1)[often], ref.v[often], atol=1e-6)


@pytest.mark.parametrize("beta", [0.2, 1.0, 3.0])
def test_soft_q_reaches_soft_value_iteration_on_a_small_world(beta):
    """Uniform behaviour (ε = 1) is fine off-policy: the soft target does not depend on it."""
    mdp = compile_env(GridWorldEnv(layout=SMALL_CLIFF))
    ref = solve(mdp, "soft", beta=beta, gamma=0.9)
    state, _ = learn(
        mdp, hyper("soft", alpha=0.5, gamma=0.9, beta=beta, eps_start=1.0, eps_end=1.0, max_steps=50), [0], 3000
    )
    live = live_states(mdp)
    scale = np.abs(ref.q[live]).max()
    np.testing.assert_allclose(state.q[0][live], ref.q[live], atol=1e-5 * scale)
    np.testing.assert_allclose(softmax_policy(state.q[0])[live], ref.pi[live], atol=1e-5)


def test_soft_q_on_slippery_world_learns_the_soft_backup_not_the_posterior():
    """With stochastic moves the sampled soft target averages over outcomes (the variational
    backup), so with a small, shrinking step size it lands on soft VI, not the optimistic posterior."""
    mdp = compile_env(GridWorldEnv(layout=("....", "S.#G"), is_slippery=True, goal_reward=5.0))
    soft = solve(mdp, "soft", beta=1.0, gamma=0.9)
    posterior = solve(mdp, "posterior", beta=1.0, gamma=0.9)
    state = AgentState.fresh(mdp, [0])
    for alpha in (0.1, 0.03, 0.01):  # α may change between chunks
        train_chunk(mdp, state, hyper("soft", alpha=alpha, gamma=0.9, eps_start=1.0, eps_end=1.0, max_steps=30), 1500)
    live = live_states(mdp)
    gap = np.abs(soft.q - posterior.q)[live].max()
    error = np.abs(state.q[0] - soft.q)[live].max()
    assert gap > 0.3
    assert error < 0.1
    assert np.abs(state.q[0] - posterior.q)[live].max() > gap - error


def test_sarsa_and_expected_sarsa_learn_the_safe_path(cliff_mdp):
    """Sutton & Barto's Example 6.6: with ε = 0.1 fixed, the on-policy learners walk the safe
    path and earn more online than Q-learning, which walks the edge and falls in now and then."""
    seeds = [0, 1, 2, 3, 4]
    h = dict(alpha=0.1, gamma=1.0, eps_start=0.1, eps_end=0.1, eps_decay=0.0, max_steps=10_000)
    online = {}
    paths = {}
    for algo in ("q", "sarsa", "expected_sarsa"):
        state, result = learn(cliff_mdp, hyper(algo, **h), seeds, 500)
        online[algo] = result.returns[:, -200:].mean(axis=1)
        paths[algo] = [greedy_path(cliff_mdp, state.q[i]) for i in range(len(seeds))]
    for algo in ("sarsa", "expected_sarsa"):
        assert online[algo].min() > online["q"].max(), (algo, online)
        assert online[algo].mean() > online["q"].mean() + 10
        for path in paths[algo]:
            assert len(path) > 13 and path[-1] == 35  # longer, and it does reach the goal
            assert len(ROW_ABOVE_CLIFF & set(path)) <= 1
    for path in paths["q"]:
        assert len(path) == 13 and ROW_ABOVE_CLIFF <= set(path)


# -- chunks, seeds, reproducibility -------------------------------------------------------------


def assert_same_training(a: tuple[AgentState, list[ChunkResult]], b: tuple[AgentState, list[ChunkResult]]):
    (sa, ra), (sb, rb) = a, b
    np.testing.assert_array_equal(sa.q, sb.q)
    np.testing.assert_array_equal(sa.rng, sb.rng)
    np.testing.assert_array_equal(sa.visits, sb.visits)
    assert sa.episode == sb.episode
    for field in ("returns", "lengths", "truncated", "entropy"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(r, field) for r in ra], axis=1),
            np.concatenate([getattr(r, field) for r in rb], axis=1),
            err_msg=field,
        )
    np.testing.assert_array_equal(np.concatenate([r.epsilon for r in ra]), np.concatenate([r.epsilon for r in rb]))


def chunked(mdp: TabularMDP, h: Hyper, seeds: list[int], sizes: list[int]):
    state = AgentState.fresh(mdp, seeds)
    return state, [train_chunk(mdp, state, h, n) for n in sizes]


@pytest.mark.parametrize("algo", ALGOS)
def test_chunked_training_is_bit_for_bit_one_long_call(slippery_mdp, algo):
    h = hyper(algo, alpha=0.3, eps_decay=0.003, max_steps=100)
    one = chunked(slippery_mdp, h, [3, 4], [300])
    three = chunked(slippery_mdp, h, [3, 4], [7, 100, 193])
    assert_same_training(one, three)
    assert one[0].episode == 300 and one[0].visits.sum() == one[1][0].lengths.sum()


@pytest.mark.parametrize("algo", ALGOS)
def test_seed_block_of_a_multi_seed_run_is_the_single_seed_run(slippery_mdp, algo):
    h = hyper(algo, max_steps=100)
    many, (r_many,) = chunked(slippery_mdp, h, [5, 6, 7], [120])
    for j in range(3):
        one, (r_one,) = chunked(slippery_mdp, h, [5 + j], [120])
        np.testing.assert_array_equal(many.q[j], one.q[0])
        np.testing.assert_array_equal(many.rng[j], one.rng[0])
        np.testing.assert_array_equal(many.visits[j], one.visits[0])
        for field in ("returns", "lengths", "truncated", "entropy"):
            np.testing.assert_array_equal(getattr(r_many, field)[j], getattr(r_one, field)[0])


def test_same_seed_same_run_other_seed_other_run(slippery_mdp):
    h = hyper("soft", max_steps=100)
    a, (ra,) = chunked(slippery_mdp, h, [11], [80])
    b, (rb,) = chunked(slippery_mdp, h, [11], [80])
    c, (rc,) = chunked(slippery_mdp, h, [12], [80])
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(ra.returns, rb.returns)
    assert not np.array_equal(ra.returns, rc.returns)
    assert not np.array_equal(a.q, c.q)


def test_train_in_chunks_matches_one_chunk_through_the_run_api():
    config = TrainConfig(algo="expected_sarsa", episodes=90, seeds=2, seed=3, max_steps=200)
    a = train(config, chunk_episodes=90)
    b = train(config, chunk_episodes=13)
    np.testing.assert_array_equal(a.state.q, b.state.q)
    ta, tb = a.episode_table(), b.episode_table()
    assert ta.keys() == tb.keys()
    for column in ta:
        np.testing.assert_array_equal(ta[column], tb[column], err_msg=column)


# -- the edges of an episode --------------------------------------------------------------------


@pytest.mark.parametrize("algo", ALGOS)
def test_step_cap_truncates_every_cliff_episode(cliff_mdp, algo):
    _, result = learn(cliff_mdp, hyper(algo, max_steps=5), [0, 1], 50)
    assert (result.lengths == 5).all()  # the goal is 13 steps away
    assert result.truncated.all()


@pytest.mark.parametrize("algo", ALGOS)
def test_truncated_flag_means_the_cap_ended_it(algo):
    mdp = compile_env(GridWorldEnv(layout=("S.G",), goal_reward=10.0))
    _, result = learn(mdp, hyper(algo, eps_start=1.0, eps_end=1.0, max_steps=5), [0, 1, 2], 100)
    reached = result.returns > 0  # only entering the goal pays +10
    assert (result.lengths <= 5).all()
    np.testing.assert_array_equal(result.truncated, ~reached)
    assert (result.lengths[result.truncated] == 5).all()
    assert result.truncated.any() and (~result.truncated).any()


LINE = ("GS.",)
"""0 goal, 1 start, 2 floor. From the start (urdl): up/down bump back to 1, left ends, right to 2."""
GOAL_R, STEP_R, GAMMA = 5.0, -1.0, 0.9


@pytest.mark.parametrize(("algo", "beta"), [(a, 1.0) for a in ALGOS] + [("soft", 2.5)])
def test_termination_does_not_bootstrap_and_truncation_does(algo, beta):
    """One step per episode (max_steps = 1), α = 1, Q preset to known values: the single updated
    entry is β·r after entering the goal, and β·r + γ·V(s') after a step cut by the cap."""
    mdp = compile_env(GridWorldEnv(layout=LINE, goal_reward=GOAL_R, step_reward=STEP_R))
    preset = np.array([[10.0] * 4, [3.0] * 4, [10.0] * 4])
    scale = beta if algo == "soft" else 1.0
    bonus = math.log(4) if algo == "soft" else 0.0  # log Σ exp of four equal values c is c + ln 4
    expected = {
        0: scale * STEP_R + GAMMA * (3.0 + bonus),  # up: bumps back into the start, truncated
        1: scale * STEP_R + GAMMA * (10.0 + bonus),  # right: floor, truncated
        2: scale * STEP_R + GAMMA * (3.0 + bonus),  # down: bumps, truncated
        3: scale * GOAL_R,  # left: the goal; terminated, so Q(goal) = 10 must not leak in
    }
    seen = set()
    for seed in range(40):
        state = AgentState.fresh(mdp, [seed])
        state.q[0] = preset
        h = hyper(algo, alpha=1.0, gamma=GAMMA, beta=beta, eps_start=1.0, eps_end=1.0, max_steps=1)
        result = train_chunk(mdp, state, h, 1)
        changed = np.flatnonzero(state.q[0] != preset)
        assert changed.size == 1 and changed[0] // 4 == 1
        a = int(changed[0] % 4)
        assert state.q[0, 1, a] == pytest.approx(expected[a], rel=1e-12)
        assert bool(result.truncated[0, 0]) == (a != 3)
        assert result.lengths[0, 0] == 1
        seen.add(a)
    assert seen == {0, 1, 2, 3}


def test_one_step_to_goal_gives_the_reward_exactly():
    mdp = compile_env(GridWorldEnv(layout=("SG",), goal_reward=7.0))
    state, result = learn(mdp, hyper("q", alpha=1.0, eps_start=0.0, eps_end=0.0, max_steps=10), [0], 30)
    assert state.q[0, 0, 1] == 7.0  # right, into the goal: no bootstrap
    assert (result.returns[:, -5:] == 7.0).all() and (result.lengths[:, -5:] == 1).all()


def test_epsilon_follows_the_study_schedule_across_chunks(cliff_mdp):
    h = hyper("q", eps_start=0.9, eps_end=0.1, eps_decay=0.01, max_steps=20)
    _, results = chunked(cliff_mdp, h, [0], [30, 41, 29])
    eps = np.concatenate([r.epsilon for r in results])
    assert eps.tolist() == [max(0.9 - e * 0.01, 0.1) for e in range(100)]
    assert eps[0] == 0.9 and eps[-1] == 0.1
    assert [r.episode0 for r in results] == [0, 30, 71]


# -- numerics ----------------------------------------------------------------------------------

BETAS = [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3, 1e4]


@pytest.mark.parametrize("env_fixture", ["cliff_mdp", "slippery_mdp"])
@pytest.mark.parametrize("alpha", [0.5, 1.0])
def test_soft_q_stays_finite_over_the_beta_range(request, env_fixture, alpha):
    """The study's code fails at β = 100 ("probabilities do not sum to 1"); ours must not."""
    mdp = request.getfixturevalue(env_fixture)
    for beta in BETAS:
        state, result = learn(mdp, hyper("soft", alpha=alpha, beta=beta, eps_decay=0.02, max_steps=300), [0, 1], 40)
        assert np.isfinite(state.q).all(), beta
        assert np.isfinite(result.returns).all() and np.isfinite(result.entropy).all(), beta
        assert (result.entropy >= -1e-12).all() and (result.entropy <= math.log(4) + 1e-12).all()
        pi = softmax_policy(state.q)
        assert np.isfinite(pi).all()
        np.testing.assert_allclose(pi.sum(axis=-1), 1.0, atol=1e-12)
        if beta >= 1:  # the cliff's β·(-100) really reached the table (α ≥ 0.5)
            assert state.q.min() <= -50 * beta


@pytest.mark.parametrize("algo", ["q", "sarsa", "expected_sarsa"])
def test_hard_learners_stay_finite_at_alpha_one(slippery_mdp, algo):
    state, result = learn(slippery_mdp, hyper(algo, alpha=1.0, gamma=1.0, max_steps=500), [0], 50)
    assert np.isfinite(state.q).all() and np.isfinite(result.returns).all()
    np.testing.assert_allclose(greedy_policy(state.q).sum(axis=-1), 1.0)


def test_the_policy_without_exploration_is_read_one_way():
    from rlinf.core.policy import policy_without_exploration

    q = np.array([[1.0, 3.0, 3.0, 0.0]])
    np.testing.assert_allclose(policy_without_exploration(q, soft=False), [[0, 0.5, 0.5, 0]])
    np.testing.assert_allclose(policy_without_exploration(q, soft=False, ties="first"), [[0, 1, 0, 0]])
    e = np.exp(q - q.max())
    np.testing.assert_allclose(policy_without_exploration(q, soft=True), e / e.sum())
    with pytest.raises(ValueError, match="unknown tie rule"):
        policy_without_exploration(q, soft=False, ties="random")
