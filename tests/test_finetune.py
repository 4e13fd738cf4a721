"""rlinf.study.finetune: the fair fine-tuning comparison — thresholds relative to each learner's own
optimum, "reached and held", censored runs counted, all four paying goals, the same learner for
both pretrainings — and the ``finetune`` CLI. References are written here."""

from __future__ import annotations

import csv
import io
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.envs import GOAL_NAMES
from rlinf.study.finetune import (
    CONDITIONS,
    FINETUNE_COLUMNS,
    FinetuneResult,
    FinetuneRun,
    censored_median,
    initial_q,
    pretrain_finetune,
    sign_test,
)
from rlinf.study.multigoal import MultiGoalConfig, policy_of, policy_outcomes, pretrain, variant_mdp

SMALL = MultiGoalConfig(seeds=2, pretrain_episodes=200, finetune_episodes=20, hold=3)


@pytest.fixture(scope="module")
def small_pretrained():
    return pretrain(SMALL)


@pytest.fixture(scope="module")
def all_goals(small_pretrained):
    return pretrain_finetune(SMALL, small_pretrained, goals=GOAL_NAMES)


def reference_hold(curve: list[float], threshold: float, hold: int) -> float:
    """The first index e with curve[e..e+hold-1] all >= threshold, by a plain loop; NaN if none."""
    for e in range(len(curve) - hold + 1):
        if all(x >= threshold for x in curve[e : e + hold]):
            return float(e)
    return math.nan


def synthetic_run(curves: np.ndarray, optimum: float, threshold: float = 0.9, hold: int = 3) -> FinetuneRun:
    ev = {c: curves for c in CONDITIONS}
    return FinetuneRun("north", variant_mdp("north"), {"q": optimum, "soft": optimum}, threshold, hold, {}, ev, ev)


def test_reached_and_held_matches_a_plain_loop():
    rng = np.random.default_rng(4)
    curves = np.round(rng.uniform(0, 8, size=(40, 25)))
    run = synthetic_run(curves, optimum=7.0)
    got = run.episodes_to_hold("scratch/q")
    want = [reference_hold(list(row), 0.9 * 7.0, 3) for row in curves]
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_array_equal(got[~np.isnan(got)], np.asarray(want)[~np.isnan(want)])
    assert np.isnan(got).any() and (~np.isnan(got)).any()  # both kinds occur


def test_first_hit_is_not_enough_and_the_threshold_is_relative_to_the_own_optimum():
    curve = np.array([[0.0, 6.5, 0.0, 6.5, 6.5, 6.5, 6.5]])
    assert synthetic_run(curve, 7.0).episodes_to_hold("scratch/q")[0] == 3.0  # not 1: it fell back
    negative = synthetic_run(np.array([[-12.0, -10.9, -10.5, -10.2]]), -10.0, hold=2)
    assert negative.threshold_return("scratch/q") == pytest.approx(-11.0)  # within 10% of |−10|
    assert negative.episodes_to_hold("scratch/q")[0] == 1.0


def test_censored_median_and_sign_test_against_references():
    assert censored_median(np.array([3.0, np.nan, 1.0])) == 3.0
    assert censored_median(np.array([3.0, np.nan, np.nan, 1.0])) == math.inf  # half never: median is "never"
    assert censored_median(np.array([2.0, 4.0])) == 3.0

    def two_sided(k: int, n: int) -> float:  # sum of the binomial(n, 1/2) pmf no likelier than k's
        pmf = [math.comb(n, i) / 2**n for i in range(n + 1)]
        return min(1.0, sum(p for p in pmf if p <= pmf[k] * (1 + 1e-12)))

    for wins, losses in [(7, 24), (15, 17), (0, 6), (3, 3), (10, 0)]:
        assert sign_test(wins, losses) == pytest.approx(two_sided(wins, wins + losses))
    assert sign_test(0, 0) == 1.0


def test_initial_q_converts_each_pretraining_to_the_learners_units(small_pretrained):
    beta = SMALL.beta
    hard, soft = small_pretrained.states["hard"].q, small_pretrained.states["soft"].q
    np.testing.assert_array_equal(initial_q(small_pretrained, "hard-pretrained/q"), hard)
    np.testing.assert_allclose(initial_q(small_pretrained, "soft-pretrained/q"), soft / beta)
    np.testing.assert_allclose(initial_q(small_pretrained, "hard-pretrained/soft"), hard * beta)
    np.testing.assert_array_equal(initial_q(small_pretrained, "soft-pretrained/soft"), soft)
    assert not initial_q(small_pretrained, "scratch/soft").any()


def reference_soft_optimum(goal: str, beta: float, gamma: float) -> float:
    """Soft VI on the variant's gymnasium P, then the softmax policy's expected return (linear solve)."""
    rewards = tuple(10.0 if g == goal else 0.0 for g in GOAL_NAMES)
    env = gym.make("rlinf/MultiGoal-v0", goal_rewards=rewards).unwrapped
    n = env.observation_space.n
    v = np.zeros(n)
    for _ in range(20_000):
        q = np.array(
            [
                [sum(p * (beta * r + (0 if d else gamma * v[s2])) for p, s2, r, d in env.P[s][a]) for a in range(4)]
                for s in range(n)
            ]
        )
        new = np.log(np.exp(q - q.max(1, keepdims=True)).sum(1)) + q.max(1)
        if np.abs(new - v).max() < 1e-12:
            break
        v = new
    pi = np.exp(q - new[:, None])
    t, r = np.zeros((n, n)), np.zeros(n)
    for s in range(n):
        for a in range(4):
            for p, s2, rew, d in env.P[s][a]:
                r[s] += pi[s, a] * p * rew
                if not d:
                    t[s, s2] += pi[s, a] * p
    live = [s for s in range(n) if s not in env.goals]
    start = int(np.argmax(env.initial_state_distrib))
    return float(np.linalg.solve(np.eye(len(live)) - t[np.ix_(live, live)], r[live])[live.index(start)])


def test_every_goal_every_condition_and_own_optima(all_goals):
    assert list(all_goals.runs) == list(GOAL_NAMES)
    for goal, run in all_goals.runs.items():
        assert run.optimum["q"] == pytest.approx(7.0)
        assert run.optimum["soft"] == pytest.approx(reference_soft_optimum(goal, SMALL.beta, SMALL.gamma), rel=1e-6)
        assert run.threshold_return("hard-pretrained/soft") == pytest.approx(0.9 * run.optimum["soft"])
        for c in CONDITIONS:
            assert run.evaluation[c].shape == (2, 21) and np.all((run.p_goal[c] >= 0) & (run.p_goal[c] <= 1 + 1e-9))
    summary = all_goals.summary()
    for c in CONDITIONS:
        assert summary[c]["runs"] == 8 and summary[c]["held"] + summary[c]["censored"] == 8


def test_evaluation_is_the_exact_return_of_the_policy_without_exploration(small_pretrained):
    r = pretrain_finetune(replace(SMALL, goal="west", finetune_episodes=1), small_pretrained)
    run = r.runs["west"]
    for c in CONDITIONS:
        pi = policy_of(initial_q(small_pretrained, c), c.endswith("/soft"), SMALL.hard_policy)
        np.testing.assert_allclose(run.evaluation[c][:, 0], policy_outcomes(run.variant, pi, 200)[0])
    np.testing.assert_allclose(
        run.evaluation["scratch/q"][:, 0], -3.0
    )  # argmax of Q = 0: straight up to north, paying 0


def test_table_keeps_the_columns_and_labels_goals(all_goals, small_pretrained):
    table = all_goals.table()
    assert list(table) == list(FINETUNE_COLUMNS) and len(table["condition"]) == 4 * 6 * 2 * 20
    assert "hard-pretrained/q@north" in set(table["condition"])
    one = pretrain_finetune(SMALL, small_pretrained).table()
    assert set(one["condition"]) == set(CONDITIONS)
    assert "sign test" in all_goals.verdict()


def reaching(at: list[int], n: int = 21) -> np.ndarray:
    """Curves at 0 until episode at[i], then at the optimum 7 for good."""
    return np.array([[0.0] * e + [7.0] * (n - e) for e in at])


def test_the_verdict_withholds_robust_when_the_tie_rules_disagree(small_pretrained):
    """Hard-pretrained Q-learning holds from episode 0 under the arg max (every tied seed happens to
    start at the paying goal) but not with ties split: 8/8 pairs one way, 4/4 the other."""
    runs = {}
    for goal in GOAL_NAMES:
        ev = {c: reaching([5, 5]) for c in CONDITIONS}
        ev["hard-pretrained/q"] = reaching([0, 0])
        other = {c: ev[c] for c in CONDITIONS if c.endswith("/q")}
        other["hard-pretrained/q"] = reaching([9, 1])  # one seed slower than soft's 5, one faster
        optimum = {"q": 7.0, "soft": 7.0}
        runs[goal] = FinetuneRun(goal, variant_mdp(goal), optimum, 0.9, 3, {}, ev, ev, other)
    r = FinetuneResult(SMALL, small_pretrained, runs)
    assert r.paired("q") == (0, 8, 0, pytest.approx(sign_test(0, 8)))
    assert r.paired("q", other_rule=True) == (4, 4, 0, 1.0)
    text = r.verdict()
    assert "its policy acts by the arg max, first index on ties" in text
    assert "2/2 hard-pretrained and 0/2 soft-pretrained seeds hold exactly equal Q" in text
    assert "with the policy read by greedy with ties split evenly: soft faster in 4, hard in 4" in text
    assert "no robust difference: it hangs on the tie rule (arg max: hard-pretrained sooner at p = 0.0078; " in text
    assert "ties split: no difference at p = 1)" in text
    assert ": a robust difference: hard-pretrained" not in text  # never the bare claim
    for goal in GOAL_NAMES:  # both rules find it: robust, and said so
        runs[goal].other_evaluation["hard-pretrained/q"] = reaching([0, 0])
    assert "hold the threshold sooner, under both tie rules" in FinetuneResult(SMALL, small_pretrained, runs).verdict()


def test_q_runs_are_evaluated_under_both_tie_rules_without_retraining(small_pretrained):
    """The other-rule curves of an arg-max run are the curves of a split run: training never reads the rule."""
    argmax = pretrain_finetune(replace(SMALL, goal="east"), small_pretrained).runs["east"]
    split = pretrain_finetune(replace(SMALL, goal="east", hard_policy="split"), small_pretrained).runs["east"]
    assert set(argmax.other_evaluation) == {c for c in CONDITIONS if c.endswith("/q")}
    for c in argmax.other_evaluation:
        np.testing.assert_array_equal(argmax.other_evaluation[c], split.evaluation[c])
        np.testing.assert_array_equal(split.other_evaluation[c], argmax.evaluation[c])
    for c in CONDITIONS:
        np.testing.assert_array_equal(argmax.training[c].returns, split.training[c].returns)


@pytest.mark.slow
def test_default_run_does_not_call_the_tie_rules_advantage_robust():
    """The reviewed defaults (8 seeds, all four goals): under the arg max every tied hard seed starts at
    north, so hard-pretrained/q holds from episode 0 there; with ties split the difference goes away."""
    config = MultiGoalConfig()
    r = pretrain_finetune(config, goals=GOAL_NAMES)
    assert r.tied_at_start("hard") == 8
    np.testing.assert_array_equal(r.runs["north"].episodes_to_hold("hard-pretrained/q"), np.zeros(8))
    wins, losses, _, p = r.paired("q")
    w2, l2, _, p2 = r.paired("q", other_rule=True)
    assert losses > wins and p < 0.05 and p2 >= 0.05  # the arg max alone finds hard faster
    text = r.verdict()
    assert "8/8 hard-pretrained" in text and "it hangs on the tie rule" in text
    assert ": a robust difference: hard-pretrained" not in text


def test_the_exact_curve_starts_before_fine_tuning(all_goals):
    h = all_goals.evaluation_history("soft-pretrained/q")
    assert h.n == all_goals.episodes + 1
    np.testing.assert_array_equal(h.returns[:, : h.n], all_goals.evaluation("soft-pretrained/q"))
    np.testing.assert_array_equal(
        h.returns[:, 0],
        [run.evaluation["soft-pretrained/q"][i, 0] for run in all_goals.runs.values() for i in range(2)],
    )


# -- CLI -----------------------------------------------------------------------------------


def rlinf(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rlinf", *args], cwd=cwd, capture_output=True, text=True, timeout=300, check=False
    )


def test_cli_finetune_all_goals_writes_the_documented_columns(tmp_path):
    proc = rlinf(
        tmp_path,
        "finetune",
        "--goal",
        "all",
        "--seeds",
        "2",
        "--pretrain",
        "40",
        "--episodes",
        "10",
        "--hold",
        "2",
        "--out",
        "finetune.csv",
    )
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "finetune.csv").read_text()
    assert text.splitlines()[0] == "condition,seed,episode,return,length,eval_return,p_goal"
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 4 * 6 * 2 * 10
    assert {r["condition"] for r in rows} == {f"{c}@{g}" for c in CONDITIONS for g in GOAL_NAMES}
    assert "soft-pretrained/q: reached and held by" in proc.stdout and "sign test" in proc.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["finetune", "--goal", "up", "--out", "x.csv"], "invalid choice: 'up'"),
        (["finetune", "--hold", "0", "--out", "x.csv"], "hold must be >= 1"),
        (["finetune", "--size", "10", "--out", "x.csv"], "size must be an odd"),
    ],
)
def test_cli_finetune_bad_input_exits_2_with_one_line(tmp_path, args, message):
    proc = rlinf(tmp_path, *args)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()
