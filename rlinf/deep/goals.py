"""Fig. 4.1, deep: which of the four goals do soft and hard learners' rollouts reach from the start?

For each pair (SAC vs TD3 on the continuous world, soft DQN vs DQN on the discrete one) every
learner trains 2 blocks × K seeds as one vmapped program, then rolls out ``rollouts`` episodes per
seed from the start (x ~ N(0, 0.1²)) with its policy without exploration. Per seed: the share of
rollouts ending at each goal (and at none), the entropy (nats) of the shares over the goals among
rollouts that reached one (log 4 = 1.386: all four evenly; 0: one goal or none), and the goals
with at least ``MIN_SHARE`` of the rollouts. The unit is the seed (one trained agent), never its
rollouts: per seed index, d = entropy(soft) − entropy(hard), tested block by block by
:func:`rlinf.study.replication.replicated` (robust only when every block agrees).

Symmetry caveats: the world is symmetric under quarter turns, so any commitment is broken by the
seed (initial weights, exploration), never by the world, and the four goals are exchangeable: a
share vector is read through its entropy, not through which goal it favours. Seeds are paired by
index only (soft seed s and hard seed s share nothing but the number). A deterministic TD3 actor
can still reach several goals, because the start is not exactly the origin (σ = 0.1), and near
the symmetric saddle a small offset can pick a different goal; DQN's greedy policy likewise.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import jax
import numpy as np

from rlinf.deep import driver, learners
from rlinf.deep.multigoal_env import GOAL_NAMES
from rlinf.deep.multigoal_jax import MultiGoal
from rlinf.study.replication import Verdict, replicated, seed_blocks

PAIRS = {"continuous": ("sac", "td3"), "discrete": ("soft-dqn", "dqn")}
"""(soft, hard) learner of each action space."""
DIRECTIONS = ("soft-more-goals", "hard-more-goals")
MIN_SHARE = 0.05
"""A goal counts as reached by a seed when at least this share of its rollouts end there."""
WORKERS = 2
"""Learners trained at once (one per core of the machine this was sized on)."""
ROLLOUT_STREAM = 7_000_003
"""Rollouts of a learner with first seed s use ``jax.random.key(s + ROLLOUT_STREAM)``."""


@dataclass(frozen=True)
class Settings:
    seeds: int = 8
    """K, seeds per block (a sign test over 8 units needs all 8 to call a difference)."""
    blocks: int = 2
    """Disjoint seed blocks; the verdict is robust only when every block agrees."""
    first_seed: int = 0
    steps: int = 16_000
    """Env steps per seed."""
    rollouts: int = 64
    """Evaluation episodes per seed."""
    beta: float = learners.DEFAULT_BETA
    """β of soft DQN and SAC."""
    actuation_cost: float = 30.0
    distance_power: int = 2


@dataclass(frozen=True)
class SeedGoals:
    seed: int
    shares: list[float]
    """Share of rollouts ending at each goal (east, north, west, south)."""
    none: float
    """Share of rollouts that reached no goal in 30 steps."""
    entropy: float
    goals_reached: int


def goal_stats(seed: int, goals: np.ndarray) -> SeedGoals:
    """One seed's rollouts (goal index per rollout, −1 none) as shares, their entropy and the count."""
    counts = np.bincount(goals + 1, minlength=5)
    n = max(1, goals.size)
    at_goals = counts[1:]
    reached = at_goals.sum()
    p = at_goals / reached if reached else np.zeros(4)
    entropy = float(-np.sum(p[p > 0] * np.log(p[p > 0])))
    shares = at_goals / n
    return SeedGoals(seed, [float(s) for s in shares], float(counts[0] / n), entropy, int(np.sum(shares >= MIN_SHARE)))


def world_for(algo: str, settings: Settings) -> MultiGoal:
    return MultiGoal(
        discrete=algo in learners.DISCRETE,
        actuation_cost=settings.actuation_cost,
        distance_power=settings.distance_power,
    )


def learner_for(algo: str, settings: Settings, **overrides) -> learners.Learner:
    cfg = learners.config(algo, steps=settings.steps, beta=settings.beta, **overrides)
    return learners.build(algo, world_for(algo, settings), cfg)


def train_and_roll(
    algo: str, settings: Settings, progress: Callable[[str, int, int], None] | None = None
) -> tuple[list[SeedGoals], np.ndarray]:
    """Train every seed of every block of ``algo`` at once; its per-seed goals and the rollout paths."""
    learner = learner_for(algo, settings)
    seeds = [s for block in seed_blocks(settings.first_seed, settings.seeds, settings.blocks) for s in block]

    def on_chunk(done, _carry, _log):
        if progress is not None:
            progress(algo, done, learner.iterations)
        return True

    carry, _ = driver.train(learner.init, learner.run, seeds, learner.iterations, chunk=500, on_chunk=on_chunk)
    roll = learners.rollout_fn(learner, settings.rollouts)
    goals, paths = roll(carry, jax.random.key(settings.first_seed + ROLLOUT_STREAM))
    goals = np.asarray(goals)
    return [goal_stats(s, goals[i]) for i, s in enumerate(seeds)], np.asarray(paths)


def summary(per_seed: list[SeedGoals]) -> dict:
    return {
        "mean_goals_reached": float(np.mean([s.goals_reached for s in per_seed])),
        "mean_entropy": float(np.mean([s.entropy for s in per_seed])),
        "mean_none": float(np.mean([s.none for s in per_seed])),
        "per_seed": [s.__dict__ for s in per_seed],
    }


def verdict(soft: list[SeedGoals], hard: list[SeedGoals], settings: Settings) -> Verdict:
    blocks = []
    for block in seed_blocks(settings.first_seed, settings.seeds, settings.blocks):
        d = [next(s.entropy for s in soft if s.seed == seed) - next(h.entropy for h in hard if h.seed == seed)
             for seed in block]  # fmt: skip
        blocks.append((list(block), np.asarray(d)))
    return replicated(blocks, *DIRECTIONS)


def run(
    settings: Settings, pairs: tuple[str, ...] = tuple(PAIRS), progress: Callable[[str, int, int], None] | None = None
) -> dict:
    """The whole study as JSON-ready data (``rlinf deep goals --json``)."""
    started = time.perf_counter()
    report: dict = {"settings": settings.__dict__, "goals": list(GOAL_NAMES), "min_share": MIN_SHARE, "pairs": {}}
    algos = [algo for pair in pairs for algo in PAIRS[pair]]
    # Two learners at a time: a compiled JAX program releases the GIL, and one program of small
    # networks keeps about one core busy.
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        done = dict(zip(algos, pool.map(lambda a: train_and_roll(a, settings, progress)[0], algos)))
    for pair in pairs:
        soft_algo, hard_algo = PAIRS[pair]
        soft, hard = done[soft_algo], done[hard_algo]
        v = verdict(soft, hard, settings)
        report["pairs"][pair] = {
            "soft": soft_algo,
            "hard": hard_algo,
            "learners": {soft_algo: summary(soft), hard_algo: summary(hard)},
            "verdict": _verdict_json(v),
        }
    report["seconds"] = round(time.perf_counter() - started, 1)
    report["max_entropy"] = math.log(4)
    return report


def _verdict_json(v: Verdict) -> dict:
    out = v.as_dict()
    return {k: (None if isinstance(x, float) and math.isnan(x) else x) for k, x in out.items()}
