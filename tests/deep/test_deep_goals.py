"""Fig. 4.1 deep: the per-seed goal statistics against arithmetic written here, the verdict's pairing
of seeds into blocks, and the discrete claim itself on a small budget — soft DQN's Boltzmann
policy keeps several goals where DQN's greedy one commits to one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlinf.deep import goals


def test_goal_stats_are_shares_entropy_and_goals_over_the_min_share():
    rollouts = np.array([0] * 10 + [1] * 6 + [3] * 3 + [2] * 1 + [-1] * 20)  # 40 rollouts, 20 reached none
    stats = goals.goal_stats(7, rollouts)
    assert stats.seed == 7
    assert stats.shares == pytest.approx([10 / 40, 6 / 40, 1 / 40, 3 / 40])
    assert stats.none == pytest.approx(0.5)
    p = np.array([10, 6, 1, 3]) / 20
    assert stats.entropy == pytest.approx(-sum(x * math.log(x) for x in p))
    assert stats.goals_reached == 3  # west's 1/40 is under 5%


def test_no_goal_reached_has_zero_entropy():
    stats = goals.goal_stats(0, np.full(16, -1))
    assert stats.entropy == 0 and stats.goals_reached == 0 and stats.none == 1


def _seed(seed: int, entropy: float) -> goals.SeedGoals:
    return goals.SeedGoals(seed, [0.25] * 4, 0.0, entropy, 4)


def test_the_verdict_pairs_seeds_by_number_and_needs_every_block():
    settings = goals.Settings(seeds=8, blocks=2)
    soft = [_seed(s, 1.2) for s in range(16)]
    hard = [_seed(s, 0.1) for s in reversed(range(16))]  # order must not matter, the seed number does
    assert goals.verdict(soft, hard, settings).word == "robust-soft-more-goals"
    hard[0] = _seed(15, 1.3)  # seed 15 (second block) now favours hard: 7 of 8 is not significant
    v = goals.verdict(soft, hard, settings)
    assert [b.word for b in v.blocks] == ["soft-more-goals", "no-difference"]
    assert v.word == "leans-soft-more-goals"  # both blocks point the same way, one is significant
    hard[1:6] = [_seed(s, 1.3) for s in (14, 13, 12, 11, 10)]  # the second block now favours hard 6 to 2
    assert goals.verdict(soft, hard, settings).word == "inconclusive"


def test_soft_dqn_keeps_more_goals_than_dqn_on_the_discrete_world():
    settings = goals.Settings(seeds=3, blocks=1, steps=12_000, rollouts=32)
    soft, _ = goals.train_and_roll("soft-dqn", settings, [0, 1, 2])
    hard, paths = goals.train_and_roll("dqn", settings, [0, 1, 2])
    assert paths.shape == (3, 32, 31, 2)
    assert all(s.entropy > 1.0 for s in soft), soft  # log 4 = 1.39: near all four goals
    assert all(h.entropy < 0.5 for h in hard), hard  # one goal, perhaps a stray second
    assert all(s.goals_reached >= 3 for s in soft)
    assert all(h.goals_reached <= 2 for h in hard)
