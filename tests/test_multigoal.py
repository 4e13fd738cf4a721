"""rlinf.multigoal: goal counting, the exact policy evaluation, fine-tuning, and its CLI."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rlinf.config import ConfigError
from rlinf.envs import GOAL_NAMES
from rlinf.exact import evaluate, solve
from rlinf.mdp import compile_env
from rlinf.policy import greedy_policy
from rlinf.multigoal import (
    CONDITIONS,
    FINETUNE_COLUMNS,
    GOALS_COLUMNS,
    NONE,
    MultiGoalConfig,
    distinct_goals,
    goal_counts,
    goal_entropy,
    goals_experiment,
    policy_outcomes,
    pretrain,
    pretrain_finetune,
    rollouts,
    start_ties,
    variant_mdp,
)

SMALL = MultiGoalConfig(seeds=2, pretrain_episodes=60, finetune_episodes=25, n_rollouts=20)


@pytest.fixture(scope="module")
def mdp():
    return compile_env("rlinf/MultiGoal-v0")


@pytest.fixture(scope="module")
def small_pretrained():
    return pretrain(SMALL)


def _towards(mdp, goal: int) -> np.ndarray:
    """The exact hard-optimal Q of the variant where only ``goal`` pays: one optimal path."""
    return solve(variant_mdp(GOAL_NAMES[goal]), "hard", gamma=0.95).q


def test_goal_counts_sum_to_the_rollouts_of_each_seed(mdp):
    rng = np.random.default_rng(0)
    q = rng.normal(size=(3, mdp.n_states, mdp.n_actions))
    for soft in (False, True):
        counts = goal_counts(mdp, q, soft, 1.0, 37, seed=1)
        assert counts.shape == (3, 5)
        np.testing.assert_array_equal(counts.sum(axis=1), [37, 37, 37])


def test_an_exact_hard_policy_towards_one_goal_reaches_only_that_goal(mdp):
    q = np.stack([_towards(mdp, g) for g in range(4)])
    counts = goal_counts(mdp, q, False, 1.0, 50, seed=3)
    np.testing.assert_array_equal(counts, 50 * np.eye(4, 5, dtype=int))
    again = goal_counts(mdp, q, False, 1.0, 50, seed=99)
    np.testing.assert_array_equal(again, counts)  # deterministic: no ties on its path
    np.testing.assert_array_equal(distinct_goals(counts), [1, 1, 1, 1])
    np.testing.assert_allclose(goal_entropy(counts), 0.0)


def test_the_exact_hard_policy_of_multigoal_ties_all_four_goals(mdp):
    """All goals pay: greedy with ties at random reaches each of them; the ties are exact."""
    q = solve(mdp, "hard", gamma=0.95).q[None]
    counts = goal_counts(mdp, q, False, 1.0, 400, seed=0)
    assert counts[0, NONE] == 0 and distinct_goals(counts)[0] == 4
    assert goal_entropy(counts)[0] > 1.3


def test_policy_outcomes_matches_exact_evaluation_and_sampling(mdp):
    rng = np.random.default_rng(2)
    pi = rng.random((2, mdp.n_states, mdp.n_actions)) + 0.2
    pi /= pi.sum(axis=2, keepdims=True)
    ret, length, ends = policy_outcomes(mdp, pi, 10_000)
    for i in range(2):
        ev = evaluate(mdp, pi[i])
        assert ret[i] == pytest.approx(ev.expected_return, rel=1e-6)
        assert length[i] == pytest.approx(ev.expected_length, rel=1e-6)
    np.testing.assert_allclose(ends.sum(axis=1), 1.0)
    sampled = rollouts(mdp, pi, 3000, seed=5, max_steps=10_000)
    np.testing.assert_allclose(sampled.counts() / 3000, ends, atol=0.04)


def test_policy_outcomes_of_a_policy_that_never_ends_is_all_none(mdp):
    pi = np.zeros((1, mdp.n_states, mdp.n_actions))
    pi[..., 0] = 1.0  # always up: the centre column walks into north; elsewhere it sticks at the top
    start = int(np.argmax(mdp.start))
    pi[0, start] = [0.0, 0.0, 0.0, 1.0]  # from the centre go west ...
    pi[0, start - 1] = [0.0, 1.0, 0.0, 0.0]  # ... and straight back: a loop
    ret, length, ends = policy_outcomes(mdp, pi, 200)
    assert length[0] == pytest.approx(200) and ret[0] == pytest.approx(-200)
    assert ends[0, NONE] == pytest.approx(1.0)


def test_variant_pays_only_its_goal_but_every_goal_ends():
    v = variant_mdp("east")
    entering = {int(s): float(r) for s, r in zip(v.next_state[v.terminated], v.reward[v.terminated])}
    assert sorted(entering.values()) == [0.0, 0.0, 0.0, 10.0]
    assert evaluate(v, solve(v, "hard", gamma=0.95).pi).expected_return == pytest.approx(7.0)
    with pytest.raises(ConfigError, match="unknown goal"):
        variant_mdp("up")


def test_goals_experiment_counts_every_rollout(small_pretrained):
    r = goals_experiment(SMALL, small_pretrained)
    for agent in ("hard", "soft"):
        assert r.counts(agent).sum(axis=1).tolist() == [20, 20]
    table = r.table()
    assert set(table) == set(GOALS_COLUMNS) and len(table["seed"]) == 2 * 2 * 20
    assert set(r.summary()) == {"hard", "soft"}


def test_finetune_returns_four_conditions_of_the_right_shapes(small_pretrained):
    r = pretrain_finetune(replace(SMALL, goal="west"), small_pretrained)
    assert set(r.training) == set(r.evaluation) == set(CONDITIONS)
    for c in CONDITIONS:
        assert r.training[c].n == r.evaluation[c].n == 25 and r.training[c].n_seeds == 2
        assert np.all(np.isfinite(r.evaluation[c].returns[:, :25]))
        assert np.all((r.p_goal[c] >= 0) & (r.p_goal[c] <= 1 + 1e-9))
    assert r.optimum == pytest.approx(7.0) and r.threshold_return == pytest.approx(6.3)
    ett = r.episodes_to_threshold()
    for c in CONDITIONS:
        assert ett[c].shape == (2,)
        finite = ett[c][np.isfinite(ett[c])]
        assert np.all((finite >= 0) & (finite <= 25))
    table = r.table()
    assert len(table["condition"]) == 4 * 2 * 25 and list(table) == list(FINETUNE_COLUMNS)


def test_finetune_starts_from_the_pretrained_q(small_pretrained):
    r = pretrain_finetune(replace(SMALL, finetune_episodes=1), small_pretrained)
    scratch = r.initial["hard-scratch"]
    np.testing.assert_allclose(scratch, r.initial["soft-scratch"])  # both from Q = 0
    hard = policy_outcomes(variant_mdp("north"), greedy_policy(small_pretrained.states["hard"].q), 200)[0]
    np.testing.assert_allclose(r.initial["hard-pretrained"], hard)


def test_config_rejects_bad_input():
    with pytest.raises(ConfigError, match="seeds must be >= 1"):
        MultiGoalConfig(seeds=0).validate()
    with pytest.raises(ConfigError, match="unknown goal"):
        MultiGoalConfig(goal="up").validate()


# -- CLI -----------------------------------------------------------------------------------


def rlinf(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rlinf", *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_cli_finetune_writes_the_documented_columns(tmp_path):
    proc = rlinf(tmp_path, "finetune", "--goal", "south", "--seeds", "2", "--pretrain", "40", "--episodes", "10",
                 "--out", "finetune.csv")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "finetune.csv").read_text()
    assert text.splitlines()[0] == "condition,seed,episode,return,length,eval_return,p_goal"
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 4 * 2 * 10 and {r["condition"] for r in rows} == set(CONDITIONS)
    assert "hard-pretrained" in proc.stdout and "wrote finetune.csv" in proc.stdout


def test_cli_goals_writes_one_row_per_rollout(tmp_path):
    proc = rlinf(tmp_path, "goals", "--seeds", "2", "--episodes", "40", "--rollouts", "5", "--out", "goals.csv")
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "goals.csv").read_text()
    assert text.splitlines()[0] == "agent,seed,rollout,goal,return,length"
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 2 * 2 * 5 and {r["goal"] for r in rows} <= {*GOAL_NAMES, "none"}


@pytest.mark.parametrize(
    "args, message",
    [
        (["finetune", "--goal", "up", "--out", "x.csv"], "invalid choice: 'up'"),
        (["finetune", "--seeds", "0", "--out", "x.csv"], "seeds must be >= 1"),
        (["goals", "--seeds", "0", "--out", "x.csv"], "seeds must be >= 1"),
        (["goals", "--out", "no/such/dir/x.csv"], "does not exist"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, args, message):
    proc = rlinf(tmp_path, *args)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def test_start_ties_counts_the_tied_first_moves(mdp):
    q = np.zeros((2, mdp.n_states, mdp.n_actions))
    start = int(np.argmax(mdp.start))
    q[1, start] = [1.0, 1.0, 0.0, 1.0]
    np.testing.assert_array_equal(start_ties(mdp, q), [4, 3])
