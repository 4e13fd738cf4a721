"""The verdict rules against computations written here (scipy): power, the sign test's interval,
Holm, leans/not-detected; robustness's goal probability, distinct policies and exact comparisons."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from rlinf.core.chain import chains
from rlinf.core.config import TrainConfig
from rlinf.core.mdp import compile_env
from rlinf.core.perturb import perturbed
from rlinf.study.replication import block_power, holm, replicated, sign_interval
from rlinf.study.robustness import RobustConfig, RobustResult, compare, robustness
from rlinf.study.robustness.evaluate import distinct_ids, goal_probability


@pytest.mark.parametrize("n", [5, 6, 8, 12, 20, 31])
def test_block_power_is_the_binomial_mass_of_significant_wins(n):
    """P(a two-sided exact binomial test at 0.05 is significant in the winner's direction | 80/20)."""
    significant = [k for k in range(n + 1) if k > n - k and stats.binomtest(k, n).pvalue < 0.05]
    want = sum(stats.binom.pmf(k, n, 0.8) for k in significant) if n >= 6 else 0.0
    assert block_power(n) == pytest.approx(want, abs=1e-12)


def test_two_blocks_of_eight_have_three_percent_power():
    assert block_power(8) ** 2 == pytest.approx(0.8**16, rel=1e-12)  # only 8-0 is significant at n = 8


def test_the_sign_interval_covers_the_median_at_least_95_percent():
    rng = np.random.default_rng(1)
    for n in (6, 9, 16, 40):
        k = max(j for j in range(1, n + 1) if stats.binom.cdf(j - 1, n, 0.5) <= 0.025)
        want = 1 - 2 * stats.binom.cdf(k - 1, n, 0.5)
        data = np.sort(rng.normal(size=n))
        assert sign_interval(data) == (data[k - 1], data[n - k], pytest.approx(want))
        coverage = want
        assert coverage >= 0.95
        hits = 0
        for _ in range(2000):
            lo, hi, _ = sign_interval(rng.standard_t(3, size=n) + 2.0)
            hits += lo <= 2.0 <= hi
        assert hits / 2000 >= coverage - 0.02  # sampled coverage, 2000 draws (sd ≈ 0.005)
    assert np.isnan(sign_interval(np.arange(5.0))[0])  # 5 units: no 95% interval exists


def test_holm_matches_the_step_down_rejections():
    rng = np.random.default_rng(2)
    for _ in range(300):
        ps = list(rng.uniform(0, 0.2, size=rng.integers(1, 6)))
        adjusted = holm(ps)
        for alpha in (0.01, 0.05, 0.1):
            order = np.argsort(ps)
            rejected = set()
            for rank, i in enumerate(order):  # reject while p_(j) ≤ α / (m − j)
                if ps[i] > alpha / (len(ps) - rank):
                    break
                rejected.add(int(i))
            assert {i for i, p in enumerate(adjusted) if p <= alpha} == rejected


def test_blocks_pointing_one_way_lean_and_underpowered_nulls_are_not_detected():
    one_seven = np.array([1.0] + [-1.0] * 7)  # 1 of 8 favour a: p = 0.07, not significant
    zero_eight = -np.ones(8)  # 0 of 8: p = 0.008, significant
    v = replicated([(list(range(8)), one_seven), (list(range(8, 16)), zero_eight)], "soft-faster", "scratch-faster")
    assert [b.word for b in v.blocks] == ["no-difference", "scratch-faster"] and v.word == "leans-scratch-faster"
    null = np.array([1.0, -1.0] * 4)
    small = replicated([(list(range(8)), null), (list(range(8, 16)), null)], "a", "b")
    assert small.word == "not-detected" and small.power == pytest.approx(0.8**16)
    big = np.array([1.0, -1.0] * 20)  # 40 units per block
    powered = replicated([(list(range(40)), big), (list(range(40, 80)), big)], "a", "b")
    assert powered.power >= 0.8 and powered.word == "no-difference"
    low, high, _ = sign_interval(np.concatenate([big, big]))
    assert (powered.low, powered.high) == (low, high) and low < 0 < high


def test_goal_probability_is_the_chance_of_ending_in_the_goal_within_the_cap():
    """A naive step-by-step propagation over gymnasium's own P table, written here."""
    env = gym.make("CliffWalking-v1").unwrapped
    rng = np.random.default_rng(4)
    pi = rng.dirichlet(np.ones(4) * 0.3, size=(3, 48))
    pi[0] = 0.0
    pi[0][:, 1] = 1.0  # always right: from the start it walks into the cliff, forever back to 36
    mdp = perturbed(compile_env("CliffWalking-v1"), "slip", 0.0)
    got = goal_probability(mdp, pi, chains(mdp, pi), 60)
    for b in range(3):
        mass = np.zeros(48)
        mass[36] = 1.0
        reached = 0.0
        for _ in range(60):
            nxt = np.zeros(48)
            for s in np.flatnonzero(mass):
                for a in range(4):
                    for prob, s2, _, done in env.P[s][a]:
                        if done and s2 == 47:
                            reached += mass[s] * pi[b, s, a] * prob
                        elif not done:
                            nxt[s2] += mass[s] * pi[b, s, a] * prob
            mass = nxt
        assert got[b] == pytest.approx(reached, abs=1e-12)
    assert got[0] == 0.0


def test_distinct_ids_count_equal_policies_once():
    rng = np.random.default_rng(5)
    base = rng.dirichlet(np.ones(4), size=(3, 48))
    pick = np.array([[0, 0, 1, 0, 2], [1, 1, 1, 1, 1]])
    pi = base[pick]  # [agents 2, seeds 5, S, A]
    ids = distinct_ids(pi)
    for a in range(2):
        seen = {}
        want = [seen.setdefault(pi[a, s].round(9).tobytes(), len(seen)) for s in range(5)]
        assert ids[a].tolist() == want
    assert ids[1].tolist() == [0] * 5


def by_hand(
    returns: dict[str, np.ndarray], ids: dict[str, list[int]], goal: dict[str, list[float]], seeds: int = 6
) -> RobustResult:
    """A result with given soft-b3 / q-split returns [seeds·2, 3 ps], policy ids and p_goal at p = 0."""
    config = RobustConfig(betas=(3.0,), seeds=seeds, replicates=2, kinds=("slip",), ps=(0.0, 0.1, 0.2))
    names = [a.name for a in config.agents]
    shape = (len(names), 2 * seeds, 1, 3)
    measures = {"expected_return": np.zeros(shape), "capped_return": np.zeros(shape), "p_goal": np.ones(shape)}
    policy_ids = np.zeros(shape[:2], dtype=np.int64)
    for name in returns:
        i = names.index(name)
        measures["expected_return"][i, :, 0, :] = returns[name]
        measures["p_goal"][i, :, 0, 0] = goal[name]
        policy_ids[i] = ids[name]
    return RobustResult(config, config.agents, measures, cap=100, policy_ids=policy_ids)


def test_one_policy_each_is_an_exact_comparison_not_twelve_seeds():
    same = {"soft-b3": [0] * 12, "q-split": [0] * 12}
    goal = {"soft-b3": [1.0] * 12, "q-split": [1.0] * 12}
    r = by_hand(
        {"soft-b3": np.tile([0.0, -1.0, -2.0], (12, 1)), "q-split": np.tile([0.0, -3.0, -4.0], (12, 1))}, same, goal
    )
    cmp = compare(r, "soft-b3", "q-split", "slip", "discounted")
    assert cmp.unit == "exact" and cmp.overall.word == "exact-challenger-better" and cmp.overall.blocks == []
    assert cmp.overall.estimate == pytest.approx(np.mean([-1 + 3, -2 + 4])) and cmp.from_p == 0.1
    assert "p" not in cmp.as_dict()["overall"] and cmp.distinct_policies == {"soft-b3": 1, "q-split": 1}
    equal = by_hand({"soft-b3": np.zeros((12, 3)), "q-split": np.zeros((12, 3))}, same, goal)
    assert compare(equal, "soft-b3", "q-split", "slip", "discounted").overall.word == "exact-equal"


def test_seeds_whose_policy_never_finishes_are_left_out_and_counted():
    ids = {"soft-b3": list(range(12)), "q-split": [0] * 12}
    goal = {"soft-b3": [1.0] * 8 + [0.5] * 4, "q-split": [1.0] * 12}
    soft = np.tile([0.0, 1.0, 1.0], (12, 1))
    soft[8:] = [0.0, 5.0, 5.0]  # looping seeds score best under the discounted measure
    soft[[0, 1, 6, 7]] = [0.0, -1.0, -1.0]  # …and four finishing seeds lose
    r = by_hand({"soft-b3": soft, "q-split": np.zeros((12, 3))}, ids, goal)
    cmp = compare(r, "soft-b3", "q-split", "slip", "discounted")
    assert cmp.excluded == 4 and cmp.reaches_goal == {"soft-b3": pytest.approx(8 / 12), "q-split": 1.0}
    kept = soft[:8, 1:].mean(axis=1)
    wins = [int((kept[b] > 0).sum()) for b in (slice(0, 6), slice(6, 8))]
    assert [bl.wins for bl in cmp.overall.blocks] == wins and cmp.overall.units == 8
    every = compare(r, "soft-b3", "q-split", "slip", "discounted", policies="all")
    assert every.excluded == 0 and every.overall.units == 12
    assert sum(bl.wins for bl in every.overall.blocks) == int((soft[:, 1:].mean(axis=1) > 0).sum())


@pytest.fixture(scope="module")
def trained():
    return robustness(
        RobustConfig(
            betas=(10.0,), seeds=3, replicates=1, kinds=("slip",), ps=(0.0, 0.2), train=TrainConfig(episodes=80)
        )
    )


def test_a_trained_result_counts_its_distinct_policies_and_goal_reaching_seeds(trained):
    table = trained.table()
    for agent in trained.names:
        rows = (table["agent"] == agent) & (table["p"] == 0)
        assert trained.distinct_policies(agent) == len(set(table["policy_id"][rows]))
        np.testing.assert_array_equal(trained.reaches_goal(agent), table["p_goal"][rows] >= 0.99)
        # equal ids, equal returns on every world
        for pid in set(table["policy_id"][rows]):
            same = (table["agent"] == agent) & (table["policy_id"] == pid)
            for p in (0.0, 0.2):
                values = table["expected_return"][same & (table["p"] == p)]
                assert np.ptp(values) < 1e-9


def test_the_headline_names_the_tie_rule_where_it_decides():
    from rlinf.study.robustness import headline, student_table

    ids = {n: [0] * 12 for n in ("soft-b3", "q-split", "q-first", "sarsa-split", "sarsa-first")}
    goal = {n: [1.0] * 12 for n in ids}
    level = lambda x: np.tile([0.0, x, x], (12, 1))
    returns = {"soft-b3": level(-2.0), "q-split": level(-3.0), "q-first": level(-1.0)}
    returns |= {"sarsa-split": level(-3.0), "sarsa-first": level(-1.0)}
    r = by_hand(returns, ids, goal)
    text = headline(r, "slip", "discounted")
    assert text == (
        "With slip (discounted return): soft Q-learning, β = 3 loses less than Q-learning when Q-learning's ties "
        "are split evenly but loses more than Q-learning with first-index ties (the tie rule decides)."
    )
    table = student_table(r, "slip", "discounted")
    assert table["different policies learned"][0] == "1 over 12 seeds" and table["seeds reaching the goal"][0] == "100%"


@pytest.mark.parametrize(
    "soft, word",
    [
        ([1.0] * 12, "robust-soft-b3"),
        ([-1.0] * 12, "robust-q-split"),
        ([1.0] * 6 + [1.0, 1.0, 1.0, 1.0, -1.0, -1.0], "leans-soft-b3"),  # 6-0 significant, 4-2 not
        ([1.0, -1.0] * 6, "not-detected"),  # 3-3 in blocks of 6: power 0.8⁶ squared
        ([1.0] * 6 + [-1.0] * 6, "inconclusive"),
        ([0.0] * 12, "too-few"),
    ],
)
def test_every_replicated_word_has_a_sentence(soft, word):
    ids = {"soft-b3": list(range(12)), "q-split": list(range(12))}
    goal = {"soft-b3": [1.0] * 12, "q-split": [1.0] * 12}
    returns = np.zeros((12, 3))
    returns[:, 1:] = np.asarray(soft)[:, None]
    r = by_hand({"soft-b3": returns, "q-split": np.zeros((12, 3))}, ids, goal)
    cmp = compare(r, "soft-b3", "q-split", "slip", "discounted")
    assert cmp.overall.word == word and cmp.sentence().startswith("slip, discounted return: ")
