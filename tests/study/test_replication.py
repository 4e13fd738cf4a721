"""Replicated verdicts (rlinf.study.replication) against computations written here."""

from math import comb

import numpy as np
import pytest

from rlinf.study.replication import (
    MIN_UNITS,
    combine,
    replicated,
    seed_blocks,
    sign_test,
)


def binomial_two_sided(wins: int, losses: int) -> float:
    n, k = wins + losses, min(wins, losses)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n)


@pytest.mark.parametrize("wins,losses", [(0, 0), (6, 0), (5, 1), (12, 20), (3, 3), (40, 9)])
def test_sign_test_is_the_exact_binomial(wins, losses):
    expected = 1.0 if wins + losses == 0 else binomial_two_sided(wins, losses)
    assert sign_test(wins, losses) == pytest.approx(expected, rel=1e-12)


def test_seed_blocks_are_disjoint_and_consecutive():
    blocks = seed_blocks(3, 4, 3)
    assert [list(b) for b in blocks] == [[3, 4, 5, 6], [7, 8, 9, 10], [11, 12, 13, 14]]


def test_copies_of_each_agent_do_not_make_evidence():
    """Eight agents, six better, two worse: each copied four times (its four goals). The pair
    level sign test (32 pairs, 24 vs 8) calls it; the agent level (8 units, 6 vs 2) does not."""
    agents = np.array([3.0, 5.0, 1.0, 2.0, 7.0, 4.0, -2.0, -6.0])
    pairs = np.repeat(agents, 4)
    assert sign_test(int((pairs > 0).sum()), int((pairs < 0).sum())) < 0.05
    verdict = replicated([(list(range(8)), agents)], "soft-faster", "hard-faster")
    assert verdict.blocks[0].p == pytest.approx(binomial_two_sided(6, 2))
    assert verdict.word == "not-detected"  # 8 units: power 17% to see an 80/20 split


def test_blocks_that_disagree_are_inconclusive():
    better = np.arange(1.0, 9.0)
    worse = -better
    v = replicated([(list(range(8)), better), (list(range(8, 16)), worse)], "a", "b")
    assert [b.word for b in v.blocks] == ["a", "b"]
    assert v.word == "inconclusive"


def test_every_block_agreeing_is_robust():
    d = np.arange(1.0, 9.0)
    v = replicated([(list(range(8)), d), (list(range(8, 16)), d + 1)], "a", "b")
    assert v.word == "robust-a"
    assert v.estimate == pytest.approx(float(np.median(np.concatenate([d, d + 1]))))
    assert v.low <= v.estimate <= v.high


def test_too_few_untied_units_and_nan_units():
    d = np.array([1.0, 2.0, 0.0, 0.0, np.nan, 3.0, 4.0, 5.0])  # 5 untied, one NaN dropped
    v = replicated([(list(range(8)), d)], "a", "b")
    assert (v.blocks[0].wins, v.blocks[0].ties) == (5, 2)
    assert 5 < MIN_UNITS and v.word == "too-few"
    assert combine(["too-few", "a"], "a", "b") == "inconclusive"
