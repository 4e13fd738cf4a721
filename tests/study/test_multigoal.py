"""rlinf.study.multigoal and rlinf.study.goals: the hard agent's policy choices, the perturbed world, exact goal
distributions, the per-seed summaries and verdict, and the ``goals`` CLI. References are written
here over gymnasium's own ``P`` table."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.config import ConfigError
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.exact import evaluate, solve
from rlinf.core.mdp import compile_env
from rlinf.study.goals import (
    GOALS_COLUMNS,
    SEED_COLUMNS,
    goal_entropy,
    goals_experiment,
    largest_share,
    start_ties,
)
from rlinf.study.multigoal import (
    NONE,
    MultiGoalConfig,
    policy_of,
    policy_outcomes,
    pretrain,
    rollouts,
    variant_mdp,
)
from tests.cli_in_process import rlinf

SMALL = MultiGoalConfig(seeds=3, pretrain_episodes=500, n_rollouts=20)


@pytest.fixture(scope="module")
def mdp():
    return compile_env("rlinf/MultiGoal-v0")


@pytest.fixture(scope="module")
def small_pretrained():
    return pretrain(SMALL)


def reference_goal_distribution(env, pi: np.ndarray, horizon: int = 200) -> np.ndarray:
    """P(end at north, east, south, west, cut) of policy pi[S, A], pushing the state distribution
    through env.P step by step."""
    n_s = env.observation_space.n
    d = np.zeros(n_s)
    d[int(np.argmax(env.initial_state_distrib))] = 1.0
    ends = np.zeros(5)
    for _ in range(horizon):
        nd = np.zeros(n_s)
        for s in np.flatnonzero(d):
            for a in range(4):
                for p, s2, _, done in env.P[s][a]:
                    w = d[s] * pi[s, a] * p
                    if done:
                        ends[env.goals.index(s2)] += w
                    else:
                        nd[s2] += w
        d = nd
    ends[4] = d.sum()
    return ends


def reference_argmax_goal(env, q: np.ndarray) -> str:
    """Walk np.argmax(q[s]) from the start through env.P (deterministic) to the goal it reaches."""
    s = int(np.argmax(env.initial_state_distrib))
    for _ in range(200):
        ((_, s, _, done),) = env.P[s][int(np.argmax(q[s]))]
        if done:
            return GOAL_NAMES[env.goals.index(s)]
    return "none"


def test_hard_q_ties_exactly_and_argmax_reaches_one_goal_per_seed(small_pretrained):
    """The artefact the old page measured: bit-for-bit equal Q(start, ·); the first-index arg max
    (Table 3.1) then commits every seed to the first move's goal, tie-splitting spreads it evenly."""
    env = gym.make("rlinf/MultiGoal-v0").unwrapped
    pre = small_pretrained
    q = pre.states["hard"].q
    start = int(np.argmax(env.initial_state_distrib))
    assert np.all(q[:, start] == q[:, start, :1])  # exact ties on the four first moves
    np.testing.assert_array_equal(start_ties(pre.mdp, q), [4, 4, 4])
    r = goals_experiment(SMALL, pre)
    for i in range(SMALL.seeds):
        goal = reference_argmax_goal(env, q[i])
        assert goal == "north"  # action 0 (up) is the first of the tied moves
        np.testing.assert_allclose(r.outcomes["hard"][i], np.eye(5)[GOAL_NAMES.index(goal)], atol=1e-12)
        assert r.counts("hard")[i, GOAL_NAMES.index(goal)] == SMALL.n_rollouts  # every rollout
    split = policy_of(q, soft=False, hard_policy="split")
    for i in range(SMALL.seeds):
        np.testing.assert_allclose(reference_goal_distribution(env, split[i]), [0.25, 0.25, 0.25, 0.25, 0], atol=1e-12)


def test_exact_goal_distribution_matches_the_reference_for_soft_agents(small_pretrained):
    env = gym.make("rlinf/MultiGoal-v0").unwrapped
    r = goals_experiment(SMALL, small_pretrained)
    pi = policy_of(small_pretrained.states["soft"].q, soft=True)
    for i in range(SMALL.seeds):
        np.testing.assert_allclose(r.outcomes["soft"][i], reference_goal_distribution(env, pi[i]), atol=1e-10)


def test_perturbed_world_breaks_the_ties_so_even_tie_splitting_hard_commits():
    config = MultiGoalConfig(seeds=3, pretrain_episodes=300, n_rollouts=20, perturb=1e-6, hard_policy="split")
    rewards = np.array(config.goal_rewards())
    assert np.all(np.abs(rewards - 10) <= 1e-6) and len(set(rewards)) == 4
    assert config.goal_rewards() == MultiGoalConfig(perturb=1e-6).goal_rewards()  # seeded: reproducible
    assert config.goal_rewards() != MultiGoalConfig(perturb=1e-6, seed=1).goal_rewards()
    mdp = config.pretrain_mdp()
    env = gym.make("rlinf/MultiGoal-v0", goal_rewards=tuple(rewards)).unwrapped
    paid = {
        int(s2): r for s in range(env.observation_space.n) for a in range(4) for _, s2, r, done in env.P[s][a] if done
    }
    entering = {int(s): float(r) for s, r in zip(mdp.next_state[mdp.terminated], mdp.reward[mdp.terminated])}
    assert entering == paid
    r = goals_experiment(config)
    share = largest_share(r.outcomes["hard"])
    np.testing.assert_allclose(share, 1.0)  # one goal per seed even when ties would be split
    best = GOAL_NAMES[int(np.argmax(rewards))]
    assert set(r.seed_table()["top_goal"][:3]) == {best}
    assert np.all(goal_entropy(r.outcomes["soft"]) > 1.0)  # soft still spreads over the goals
    assert r.summary()["hard"]["seeds_tied_at_start"] == 0
    # every seed shares the one world drawn for the run: the verdict says so, and which goal pays most
    u = np.random.default_rng(0 + 2_000_029).uniform(-1.0, 1.0, 4)
    assert GOAL_NAMES[int(np.argmax(10 + 1e-6 * u))] == best
    assert "All 3 seeds pretrain in one perturbed world, drawn once for the run from seed 0" in r.verdict()
    assert f"{best} pays most for every seed" in r.verdict()


def test_goal_entropy_and_largest_share_against_numpy():
    p = np.array([[0.5, 0.25, 0.25, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0], [0.1, 0.1, 0.1, 0.1, 0.6], [0, 0, 1.0, 0, 0]])
    expected_h = [-(0.5 * math.log(0.5) + 2 * 0.25 * math.log(0.25)), math.nan, math.log(4), 0.0]
    np.testing.assert_allclose(goal_entropy(p), expected_h)
    np.testing.assert_allclose(largest_share(p), [0.5, math.nan, 0.25, 1.0])
    assert math.copysign(1.0, goal_entropy(p)[3]) == 1.0  # a one-goal seed prints 0, not -0


def test_seed_table_and_verdicts(small_pretrained):
    r = goals_experiment(SMALL, small_pretrained)
    table = r.seed_table()
    assert list(table) == list(SEED_COLUMNS) and len(table["agent"]) == 2 * SMALL.seeds
    np.testing.assert_allclose(
        table["p_north"] + table["p_east"] + table["p_south"] + table["p_west"] + table["p_none"], 1.0
    )
    # 3/3 hard seeds tied at the start: the arg max commits them all to north, but that is the tie rule's
    # doing (split, the same Q-tables commit none), so the verdict gives none about commitment
    assert r.summary()["hard"]["seeds_committed"] == 3 and r.tied_seeds().all()
    text = r.verdict()
    assert "3/3 hard seeds hold exactly equal Q" in text and "(3 to north)" in text
    assert "no verdict on whether hard agents commit" in text and "perturb the goal rewards" in text
    assert "every hard seed commits to one goal" not in text and "as the study's §4 says" not in text
    split = replace(SMALL, hard_policy="split")
    r_split = goals_experiment(split, pretrain(split))
    assert r_split.summary()["hard"]["seeds_committed"] == 0
    hard = r_split.seed_table()
    rows = hard["agent"] == "hard"
    p = np.stack([hard[f"p_{g}"][rows] for g in GOAL_NAMES], axis=1)
    tied_shares = (np.abs(p - p.max(axis=1, keepdims=True)) <= 1e-9 * p.max(axis=1, keepdims=True)).sum(axis=1) > 1
    assert tied_shares.all()  # ties split: each tied seed goes a quarter of the time to every goal ...
    assert list(hard["top_goal"][rows]) == ["tie"] * SMALL.seeds  # ... so no goal is its top goal
    assert "tie" not in set(table["top_goal"])  # the arg max's seeds have one top goal each
    text = r_split.verdict()
    assert "measures the tie rule" in text and "refuted" not in text and "every hard seed commits" not in text


def test_without_ties_the_verdict_quotes_section_4_exactly():
    config = MultiGoalConfig(seeds=2, pretrain_episodes=500, n_rollouts=5, perturb=1e-6)
    r = goals_experiment(config)
    assert not r.tied_seeds().any()
    text = r.verdict()
    assert "every hard seed commits to one goal and no soft seed does" in text
    # §4 reads "... such as to explore multi-goal/multi-mode environments (fig.4.1)", nothing about hard agents
    assert '"explore multi-goal/multi-mode environments"' in text and "it says nothing of hard agents" in text


def test_rollouts_sample_the_exact_distribution(mdp):
    rng = np.random.default_rng(2)
    pi = rng.random((2, mdp.n_states, mdp.n_actions)) + 0.2
    pi /= pi.sum(axis=2, keepdims=True)
    ret, length, ends = policy_outcomes(mdp, pi, 10_000)
    for i in range(2):
        ev = evaluate(mdp, pi[i])
        assert ret[i] == pytest.approx(ev.expected_return, rel=1e-6)
        assert length[i] == pytest.approx(ev.expected_length, rel=1e-6)
    sampled = rollouts(mdp, pi, 3000, seed=5, max_steps=10_000)
    np.testing.assert_allclose(sampled.counts() / 3000, ends, atol=0.04)


def test_policy_outcomes_of_a_policy_that_never_ends_is_all_none(mdp):
    pi = np.zeros((1, mdp.n_states, mdp.n_actions))
    pi[..., 0] = 1.0
    start = int(np.argmax(mdp.start))
    pi[0, start] = [0.0, 0.0, 0.0, 1.0]  # from the centre go west ...
    pi[0, start - 1] = [0.0, 1.0, 0.0, 0.0]  # ... and straight back: a loop
    ret, length, ends = policy_outcomes(mdp, pi, 200)
    assert length[0] == pytest.approx(200) and ret[0] == pytest.approx(-200)
    assert ends[0, NONE] == pytest.approx(1.0)


def test_variant_pays_only_its_goal_and_a_larger_world_is_further():
    v = variant_mdp("east")
    entering = sorted(float(r) for r in v.reward[v.terminated])
    assert set(entering) == {0.0, 10.0}
    assert evaluate(v, solve(v, "hard", gamma=0.95).pi).expected_return == pytest.approx(10 - 3)
    big = variant_mdp("east", size=15)
    assert evaluate(big, solve(big, "hard", gamma=0.95).pi).expected_return == pytest.approx(10 - 6)
    with pytest.raises(ConfigError, match="unknown goal"):
        variant_mdp("up")


def test_config_docstring_states_the_measured_soft_episode_length():
    """The β = 1 vs β = 2 argument in MultiGoalConfig's docstring, measured exactly on the one-goal variant."""
    v = variant_mdp("north")
    doc = " ".join(MultiGoalConfig.__doc__.split())
    soft = {b: evaluate(v, solve(v, "soft", beta=b, gamma=0.95).pi).expected_length for b in (1.0, 2.0)}
    hard = evaluate(v, solve(v, "hard", gamma=0.95).pi).expected_length
    assert f"{soft[1.0]:.1f} steps long at β = 1 and {soft[2.0]:.1f} at β = 2, against {hard:g}" in doc


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("seeds", 0, r"seeds must be in 1\.\.1,000, got 0"),
        ("seeds", 1001, "seeds must be in"),
        ("n_rollouts", 0, "rollouts must be in"),
        ("pretrain_episodes", 10**7, r"pretrain episodes must be in 1\.\.1,000,000"),
        ("beta", 1e6, r"beta must be in \[0\.001, 10000\]"),
        ("hard_policy", "max", "unknown hard policy"),
        ("perturb", -1e-3, "perturb must be in"),
        ("size", 8, "size must be an odd"),
        ("hold", 0, "hold must be >= 1"),
    ],
)
def test_config_rejects_bad_input(field, value, message):
    with pytest.raises(ConfigError, match=message):
        MultiGoalConfig(**{field: value}).validate()


# -- CLI -----------------------------------------------------------------------------------


def test_cli_goals_keeps_its_columns_and_writes_per_seed_summaries(tmp_path):
    proc = rlinf(
        tmp_path,
        "goals",
        "--seeds",
        "2",
        "--episodes",
        "300",
        "--rollouts",
        "5",
        "--out",
        "goals.csv",
        "--seeds-out",
        "seeds.csv",
        "--hard-policy",
        "split",
        "--perturb",
        "1e-6",
    )
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "goals.csv").read_text()
    assert text.splitlines()[0] == "agent,seed,rollout,goal,return,length"
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 2 * 2 * 5 and {r["goal"] for r in rows} <= {*GOAL_NAMES, "none"}
    seeds = list(csv.DictReader(io.StringIO((tmp_path / "seeds.csv").read_text())))
    assert list(seeds[0]) == list(SEED_COLUMNS) and len(seeds) == 4
    hard = [r for r in seeds if r["agent"] == "hard"]
    assert all(float(r["largest_share"]) == pytest.approx(1.0) for r in hard)
    assert {r["goal"] for r in rows if r["agent"] == "hard"} == {hard[0]["top_goal"]}
    assert "every hard seed commits to one goal" in proc.stdout and "wrote goals.csv and seeds.csv" in proc.stdout
    assert list(GOALS_COLUMNS) == text.splitlines()[0].split(",")


def test_cli_goals_with_defaults_gives_no_commitment_verdict_on_tied_seeds(tmp_path):
    proc = rlinf(tmp_path, "goals", "--seeds", "2", "--rollouts", "5", "--out", "goals.csv")
    assert proc.returncode == 0, proc.stderr
    assert "hard: goal entropy 0.000 nats" in proc.stdout and "2/2 tied at the start" in proc.stdout
    assert "no verdict on whether hard agents commit" in proc.stdout
    assert "every hard seed commits to one goal" not in proc.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["goals", "--seeds", "0", "--out", "x.csv"], "seeds must be"),
        (["goals", "--perturb", "-1", "--out", "x.csv"], "perturb must be in"),
        (["goals", "--hard-policy", "max", "--out", "x.csv"], "invalid choice: 'max'"),
        (["goals", "--out", "no/such/dir/x.csv"], "does not exist"),
    ],
)
def test_cli_goals_bad_input_exits_2_with_one_line(tmp_path, args, message):
    proc = rlinf(tmp_path, *args)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()
