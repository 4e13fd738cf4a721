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

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import jax
import numpy as np

from rlinf.deep import driver, learners
from rlinf.deep.cells import run_cells
from rlinf.deep.multigoal_env import GOAL_NAMES
from rlinf.deep.multigoal_jax import MultiGoal
from rlinf.deep.settings import GoalsSettings as Settings
from rlinf.study.replication import Verdict, replicated, seed_blocks

PAIRS = {"continuous": ("sac", "td3"), "discrete": ("soft-dqn", "dqn")}
"""(soft, hard) learner of each action space."""
DIRECTIONS = ("soft-more-goals", "hard-more-goals")
MIN_SHARE = 0.05
"""A goal counts as reached by a seed when at least this share of its rollouts end there."""
ROLLOUT_STREAM = 7_000_003
"""Rollouts of a seed block with first seed s use ``jax.random.key(s + ROLLOUT_STREAM)``."""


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


@functools.cache
def learner_for(algo: str, settings: Settings) -> learners.Learner:
    """One learner per (algo, settings), kept, so every seed block of it shares one compile."""
    cfg = learners.config(algo, steps=settings.steps, beta=settings.beta)
    return learners.build(algo, world_for(algo, settings), cfg)


@functools.cache
def _roll(algo: str, settings: Settings) -> Callable:
    """The learner's jitted rollouts, kept like :func:`learner_for` (one compile for its blocks)."""
    return learners.rollout_fn(learner_for(algo, settings), settings.rollouts)


def train_and_roll(
    algo: str, settings: Settings, seeds: list[int], progress: Callable[[str, int, int], None] | None = None
) -> tuple[list[SeedGoals], np.ndarray]:
    """Train one seed block of ``algo`` as one program; its per-seed goals and the rollout paths.
    The rollouts of a block whose first seed is s use ``jax.random.key(s + ROLLOUT_STREAM)``."""
    learner = learner_for(algo, settings)
    name = f"{algo} seeds {seeds[0]}-{seeds[-1]}"

    def on_chunk(done, _carry, _log):
        if progress is not None:
            progress(name, done, learner.iterations)
        return True

    carry, _ = driver.train(learner.init, learner.run, seeds, learner.iterations, chunk=500, on_chunk=on_chunk)
    goals, paths = _roll(algo, settings)(carry, jax.random.key(seeds[0] + ROLLOUT_STREAM))
    goals = np.asarray(goals)
    return [goal_stats(s, goals[i]) for i, s in enumerate(seeds)], np.asarray(paths)


def _cell(cell: tuple[str, Settings, list[int]]) -> list[SeedGoals]:
    """One (algo, seed block) cell: its per-seed goals (a Ray task's result: no paths)."""
    algo, settings, seeds = cell
    return train_and_roll(algo, settings, seeds)[0]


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
    settings: Settings,
    pairs: tuple[str, ...] = tuple(PAIRS),
    progress: Callable[[str, int, int], None] | None = None,
    ray_address: str | None = None,
) -> dict:
    """The whole study as JSON-ready data (``rlinf deep goals --json``): one cell per (learner,
    seed block), two at a time here or as Ray tasks at ``ray_address``, the same numbers either way."""
    started = time.perf_counter()
    report: dict = {"settings": settings.__dict__, "goals": list(GOAL_NAMES), "min_share": MIN_SHARE, "pairs": {}}
    algos = [algo for pair in pairs for algo in PAIRS[pair]]
    blocks = [list(b) for b in seed_blocks(settings.first_seed, settings.seeds, settings.blocks)]
    cells = [(algo, settings, block) for algo in algos for block in blocks]
    if ray_address is None:
        results = run_cells(lambda c: train_and_roll(*c, progress)[0], cells)
    else:
        results = run_cells(_cell, cells, ray_address)
    done: dict[str, list[SeedGoals]] = {algo: [] for algo in algos}
    for (algo, _, _), per_seed in zip(cells, results):
        done[algo].extend(per_seed)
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
