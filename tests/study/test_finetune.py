"""rlinf.study.finetune: the fair fine-tuning comparison — thresholds relative to each learner's own
optimum, "reached and held", censored runs counted, all four paying goals, the same learner for
both pretrainings — and the ``finetune`` CLI. References are written here."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.envs import GOAL_NAMES
from rlinf.study.finetune import (
    CONDITIONS,
    FINETUNE_COLUMNS,
    FinetuneRun,
    censored_median,
    initial_q,
    pretrain_finetune,
)
from rlinf.study.finetune_verdict import ArmRuns, learner_verdict, sentence, unit_differences
from rlinf.study.goals import start_ties
from rlinf.study.multigoal import MultiGoalConfig, policy_of, policy_outcomes, pretrain, variant_mdp
from rlinf.study.replication import seed_blocks
from tests.cli_in_process import rlinf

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


def test_censored_median_against_references():
    assert censored_median(np.array([3.0, np.nan, 1.0])) == 3.0
    assert censored_median(np.array([3.0, np.nan, np.nan, 1.0])) == math.inf  # half never: median is "never"
    assert censored_median(np.array([2.0, 4.0])) == 3.0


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


def binomial_two_sided(wins: int, losses: int) -> float:
    n, k = wins + losses, min(wins, losses)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def planted(hard: list[float], soft: list[float], goals: int = 4) -> ArmRuns:
    """Each agent's episodes copied to all its goals; scratch at 50; no tie rule."""
    rows = lambda x: np.tile(np.asarray(x, dtype=float), (goals, 1))
    return ArmRuns(
        {"scratch": rows([50.0] * len(hard)), "hard-pretrained": rows(hard), "soft-pretrained": rows(soft)}, {}, 301.0
    )


def test_an_agents_copied_goals_are_one_unit_not_four():
    """Eight agents, soft faster for six, hard for two, each agent's pairs copied to four goals: the
    pair-level sign test (24 vs 8 of 32) calls it, the agent-level test (6 vs 2 of 8) does not."""
    hard = [20.0, 22, 25, 30, 21, 24, 10, 12]
    soft = [10.0, 12, 15, 20, 11, 14, 20, 22]
    runs = planted(hard, soft)
    pairs = (runs.episodes["hard-pretrained"] - runs.episodes["soft-pretrained"]).ravel()
    assert binomial_two_sided(int((pairs > 0).sum()), int((pairs < 0).sum())) < 0.05
    v = learner_verdict("soft", runs, seed_blocks(0, 8, 1), None)
    assert (v.verdict.blocks[0].wins, v.verdict.blocks[0].losses) == (6, 2)
    assert v.verdict.blocks[0].p == pytest.approx(binomial_two_sided(6, 2)) and v.word == "not-detected"
    assert v.verdict.estimate == pytest.approx(float(np.median(np.subtract(hard, soft))))
    assert v.medians == {
        "scratch": 50.0,
        "hard_pretrained": float(np.median(hard)),
        "soft_pretrained": float(np.median(soft)),
    }


def test_blocks_that_disagree_are_inconclusive_and_agreeing_blocks_robust():
    soft_faster = ([30.0] * 8, [10.0] * 8)
    hard_faster = ([10.0] * 8, [30.0] * 8)
    runs = planted(soft_faster[0] + hard_faster[0], soft_faster[1] + hard_faster[1])
    v = learner_verdict("soft", runs, seed_blocks(0, 8, 2), None).as_dict()
    assert [b["word"] for b in v["blocks"]] == ["soft-faster", "hard-faster"] and v["word"] == "inconclusive"
    assert [b["seeds"] for b in v["blocks"]] == [list(range(8)), list(range(8, 16))]
    assert v["blocks"][0]["p"] == pytest.approx(binomial_two_sided(8, 0))
    both = learner_verdict("soft", planted(soft_faster[0] * 2, soft_faster[1] * 2), seed_blocks(0, 8, 2), None)
    assert both.word == "robust-soft-faster"
    assert both.vs_scratch["hard_pretrained"].word == "robust-pretrained-faster"  # 30 < scratch's 50
    quick = planted(soft_faster[0] * 2, soft_faster[1] * 2)
    quick.episodes["scratch"][:] = 5.0  # scratch needs 5 episodes, both pretrainings 10 or 30
    slow = learner_verdict("soft", quick, seed_blocks(0, 8, 2), None)
    assert {v.word for v in slow.vs_scratch.values()} == {"robust-scratch-faster"}
    text = sentence(slow, "soft Q", None, None, str)
    assert "soft-pretrained against scratch: robust-scratch-faster" in text and "Holm over 3 tests" in text


def test_pairs_a_tie_rule_decides_are_left_out_and_the_other_rule_must_agree():
    """Hard-pretrained agents tied at the start reach the first goal at 0 episodes (the arg max's
    first index): those pairs leave the test; the rest decide it, and the other rule is checked."""
    hard = np.full((4, 8), 30.0)
    hard[0] = 0.0  # north, the first-index move, at 0 episodes for every tied agent
    soft = np.full((4, 8), 10.0)
    soft[:, 6:] = 40.0  # two agents where soft pretraining is slower
    tied = {"hard-pretrained": np.ones(8, bool), "soft-pretrained": np.zeros(8, bool), "scratch": np.ones(8, bool)}
    scratch = np.full((4, 8), 20.0)
    runs = ArmRuns({"scratch": scratch, "hard-pretrained": hard, "soft-pretrained": soft}, tied, 301.0)
    want = np.median((hard - soft)[1:], axis=0)  # the three goals that are evidence, by agent
    left_out = np.zeros((4, 8), dtype=bool)
    left_out[0] = True
    np.testing.assert_array_equal(unit_differences(hard, soft, left_out, 301.0), want)
    v = learner_verdict("q", runs, seed_blocks(0, 8, 1), runs)
    assert v.tie_decided == 8 and v.pairs == 32
    assert (v.verdict.blocks[0].wins, v.verdict.blocks[0].losses) == (6, 2) and v.word == "not-detected"
    all_soft = ArmRuns({**runs.episodes, "soft-pretrained": np.full((4, 8), 10.0)}, tied, 301.0)
    assert learner_verdict("q", all_soft, seed_blocks(0, 8, 1), all_soft).word == "robust-soft-faster"
    assert learner_verdict("q", all_soft, seed_blocks(0, 8, 1), runs).word == "inconclusive"  # the rules disagree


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


@pytest.mark.slow  # two blocks of 8 seeds, all four goals
def test_the_default_run_by_agent_in_two_seed_blocks():
    """The reviewed defaults (8 seeds a block, 2 blocks, all four goals): every hard-pretrained seed is
    tied at the start, so its north pair is decided by the arg max and left out; the JSON holds the
    documented keys, each block's sign test is recomputed here from the per-agent medians."""
    r = pretrain_finetune(MultiGoalConfig(), goals=GOAL_NAMES, replicates=2)
    assert r.config.seed_list == list(range(16)) and r.tied_at_start("hard") == 16
    out = r.as_json()
    assert list(out) == ["learners", "headline", "thresholds"] and list(out["learners"]) == ["q", "soft"]
    never = r.episodes + 1.0
    for learner, v in out["learners"].items():
        assert {"word", "blocks", "estimate", "low", "high", "scratch", "hard_pretrained", "soft_pretrained"} <= set(v)
        assert v["word"] in {
            *("robust-soft-faster", "robust-hard-faster", "leans-soft-faster", "leans-hard-faster"),
            *("no-difference", "not-detected", "inconclusive", "too-few"),
        }
        hard = np.stack([run.episodes_to_hold(f"hard-pretrained/{learner}") for run in r.runs.values()])
        soft = np.stack([run.episodes_to_hold(f"soft-pretrained/{learner}") for run in r.runs.values()])
        hard, soft = np.nan_to_num(hard, nan=never), np.nan_to_num(soft, nan=never)
        tied = start_ties(r.pretrained.mdp, r.pretrained.states["hard"].q) > 1 if learner == "q" else np.zeros(16, bool)
        keep = ~((hard == 0) & tied[None, :])
        assert v["tie_decided_pairs"] == int((~keep).sum()) == (16 if learner == "q" else 0)
        per_agent = [float(np.median((hard - soft)[keep[:, i], i])) for i in range(16)]
        for b, block in zip(v["blocks"], (range(8), range(8, 16))):
            d = [per_agent[i] for i in block]
            wins, losses = sum(x > 0 for x in d), sum(x < 0 for x in d)
            assert (b["seeds"], b["wins"], b["losses"]) == (list(block), wins, losses)
            assert b["p"] == pytest.approx(binomial_two_sided(wins, losses))
        assert v["scratch"] == censored_median(
            np.stack([x.episodes_to_hold(f"scratch/{learner}") for x in r.runs.values()]).ravel()
        )
    text = r.verdict()
    assert "16/16 hard-pretrained" in text and "seeds 0–7" in text and "seeds 8–15" in text


def test_the_exact_curve_starts_before_fine_tuning(all_goals):
    h = all_goals.evaluation_history("soft-pretrained/q")
    assert h.n == all_goals.episodes + 1
    np.testing.assert_array_equal(h.returns[:, : h.n], all_goals.evaluation("soft-pretrained/q"))
    np.testing.assert_array_equal(
        h.returns[:, 0],
        [run.evaluation["soft-pretrained/q"][i, 0] for run in all_goals.runs.values() for i in range(2)],
    )


# -- CLI -----------------------------------------------------------------------------------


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
    assert len(rows) == 4 * 6 * (2 * 2) * 10  # 2 seeds a block, 2 blocks by default
    assert {r["condition"] for r in rows} == {f"{c}@{g}" for c in CONDITIONS for g in GOAL_NAMES}
    assert "soft-pretrained/q: reached and held by" in proc.stdout and "sign test" in proc.stdout
    assert "seeds 0–1" in proc.stdout and "seeds 2–3" in proc.stdout  # two blocks by default


def test_cli_finetune_json_is_the_verdict_alone(tmp_path):
    args = ["finetune", "--seeds", "3", "--pretrain", "40", "--episodes", "8", "--hold", "2", "--out", "f.csv"]
    proc = rlinf(tmp_path, *args, "--replicates", "3", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert list(out) == ["learners", "headline", "thresholds"] and set(out["learners"]) == {"q", "soft"}
    assert list(out["thresholds"]) == ["0.7", "0.8", "0.9"]
    for v in out["learners"].values():
        assert v["power"] == 0.0 and all(b["power"] == 0.0 for b in v["blocks"])  # 3 agents: no test can call it
        assert v["adjusted"] == ("Holm over 4 tests" if v is out["learners"]["q"] else "Holm over 3 tests")
        assert [b["seeds"] for b in v["blocks"]] == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
        assert all(b["word"] == "too-few" for b in v["blocks"]) and v["word"] == "too-few"  # 3 agents a block
        assert all(k in v for k in ("estimate", "low", "high", "scratch", "hard_pretrained", "soft_pretrained"))
    rows = list(csv.DictReader(io.StringIO((tmp_path / "f.csv").read_text())))
    assert {int(r["seed"]) for r in rows} == set(range(9))


@pytest.mark.parametrize(
    "args, message",
    [
        (["finetune", "--goal", "up", "--out", "x.csv"], "invalid choice: 'up'"),
        (["finetune", "--hold", "0", "--out", "x.csv"], "hold must be >= 1"),
        (["finetune", "--size", "10", "--out", "x.csv"], "size must be an odd"),
        (["finetune", "--replicates", "0", "--out", "x.csv"], "replicates must be in 1..8"),
        (["finetune", "--seeds", "300", "--replicates", "8", "--out", "x.csv"], "seeds must be in"),
    ],
)
def test_cli_finetune_bad_input_exits_2_with_one_line(tmp_path, args, message):
    proc = rlinf(tmp_path, *args)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def _groups(config: MultiGoalConfig, pre) -> list:
    """run_lanes' groups as pretrain_finetune builds them locally: learner, goal, condition."""
    from rlinf.study.finetune import LEARNERS, condition_parts
    from rlinf.study.finetune_lanes import Lanes

    return [
        Lanes(goal, learner, config.seed_list, initial_q(pre, cond))
        for learner in LEARNERS
        for goal in GOAL_NAMES
        for cond in CONDITIONS
        if condition_parts(cond)[1] == learner
    ]


def test_work_units_halve_each_learner_soft_first(small_pretrained):
    from rlinf.study.finetune_lanes import work_units

    groups = _groups(SMALL, small_pretrained)
    units = work_units(groups)
    assert sorted(i for u in units for i in u) == list(range(len(groups)))  # every group once
    assert [groups[u[0]].learner for u in units] == ["soft", "soft", "q", "q"]
    for u in units:
        assert len({groups[i].learner for i in u}) == 1 and u == list(range(u[0], u[-1] + 1))  # goal by goal
    lanes = [sum(len(groups[i].seeds) for i in u) for u in units]
    assert lanes[0] == lanes[1] and lanes[2] == lanes[3]
    assert work_units(groups[:1]) == [[0]]  # one group (a Ray cell) is one unit


def test_lanes_give_the_same_outcome_in_any_unit(small_pretrained):
    """A lane's numbers do not depend on the lanes beside it: every group alone (one unit, its
    evaluations split in halves) equals the whole batch run in four units on two threads."""
    from rlinf.study.finetune_lanes import run_lanes

    groups = _groups(SMALL, small_pretrained)
    together = run_lanes(SMALL, groups)
    for g, whole in zip(groups, together):
        (alone,) = run_lanes(SMALL, [g])
        assert alone[0].returns.tobytes() == whole[0].returns.tobytes()
        for a, b in zip(alone[1:], whole[1:]):
            assert (a is None and b is None) or a.tobytes() == b.tobytes()


def test_run_lanes_counts_episodes_and_stops_when_told(small_pretrained):
    from rlinf.core.cancel import Cancelled
    from rlinf.study.finetune_lanes import run_lanes

    groups = _groups(SMALL, small_pretrained)
    seen: list[tuple[int, int]] = []
    run_lanes(SMALL, groups, on_progress=lambda done, total: seen.append((done, total)))
    total = 4 * SMALL.finetune_episodes
    assert seen[-1] == (total, total) and all(t == total for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)  # counts only grow
    with pytest.raises(Cancelled):
        run_lanes(replace(SMALL, finetune_episodes=100_000), groups, on_progress=lambda done, total: done < 50)
