"""Replicated verdicts: a paired comparison tested over independent units in disjoint seed blocks.

A study verdict ("soft pretraining fine-tunes faster", "soft Q loses less on a slippery cliff")
is a claim about independent units — one pretrained agent, one trained seed — never about the
several measurements taken of each unit (an agent's four goals). Each unit gives one paired
difference ``d`` (positive: the first arm did better). In every disjoint block of seeds the
differences get a two-sided exact sign test; the verdict is *robust* only when every block is
significant in the same direction, *no-difference* only when no block is, and *inconclusive*
when blocks disagree. The estimate is the median difference over all units, with a bootstrap
interval that resamples units.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

SIGNIFICANCE = 0.05
"""Two-sided sign-test level below which a block calls a difference."""

MIN_UNITS = 6
"""Fewest untied units with which a two-sided sign test can reach :data:`SIGNIFICANCE` (2/2⁶ < 0.05)."""

BOOTSTRAP_DRAWS = 4000
"""Resamples of the units behind the estimate's 95% interval."""

WORDS = ("robust-{a}", "robust-{b}", "no-difference", "inconclusive", "too-few")
"""The verdict's words, with ``{a}``/``{b}`` the names of the two directions."""


def seed_blocks(first_seed: int, seeds: int, replicates: int) -> list[range]:
    """Disjoint blocks of ``seeds`` consecutive seeds: S…S+K−1, S+K…S+2K−1, …"""
    return [range(first_seed + r * seeds, first_seed + (r + 1) * seeds) for r in range(replicates)]


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test of ``wins`` against ``losses`` (ties left out); 1 with no pairs."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


@dataclass(frozen=True)
class Block:
    """One seed block's test: its seeds, the units' signs, the sign test's p and its word."""

    seeds: list[int]
    wins: int
    losses: int
    ties: int
    p: float
    word: str
    median: float


@dataclass(frozen=True)
class Verdict:
    """Every block agrees (``robust-…``), none calls a difference, they disagree, or too few units."""

    word: str
    blocks: list[Block]
    estimate: float
    low: float
    high: float
    units: int

    def as_dict(self) -> dict:
        """The verdict as JSON-ready data."""
        return asdict(self)


def block_word(wins: int, losses: int, p: float, a: str, b: str) -> str:
    """One block's reading: too few untied units, a difference (which way), or none."""
    if wins + losses < MIN_UNITS:
        return "too-few"
    if p < SIGNIFICANCE:
        return a if wins > losses else b
    return "no-difference"


def combine(words: list[str], a: str, b: str) -> str:
    """The blocks' words as one: robust only if every block calls the same difference."""
    if all(w == "too-few" for w in words):
        return "too-few"
    if all(w == a for w in words):
        return f"robust-{a}"
    if all(w == b for w in words):
        return f"robust-{b}"
    if all(w == "no-difference" for w in words):
        return "no-difference"
    return "inconclusive"


def bootstrap_median(d: np.ndarray, draws: int = BOOTSTRAP_DRAWS, seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of the median of ``d``, resampling its units with replacement."""
    d = np.asarray(d, dtype=np.float64)
    if d.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    medians = np.median(d[rng.integers(0, d.size, size=(draws, d.size))], axis=1)
    low, high = np.quantile(medians, [0.025, 0.975])
    return float(low), float(high)


def replicated(blocks: list[tuple[list[int], np.ndarray]], a: str, b: str) -> Verdict:
    """The verdict over ``(seeds, per-unit differences)`` blocks; ``d > 0`` favours direction ``a``.

    Units with ``d == 0`` are ties: they count in no sign test. A NaN difference (a unit with
    nothing to compare, e.g. one whose pairs a tie rule decides) is dropped before anything.
    """
    tested = []
    for seeds, d in blocks:
        d = np.asarray(d, dtype=np.float64)
        d = d[~np.isnan(d)]
        wins, losses = int((d > 0).sum()), int((d < 0).sum())
        p = sign_test(wins, losses)
        med = float(np.median(d)) if d.size else math.nan
        tested.append(Block(list(seeds), wins, losses, int((d == 0).sum()), p, block_word(wins, losses, p, a, b), med))
    every = np.concatenate([np.asarray(d, dtype=np.float64) for _, d in blocks]) if blocks else np.zeros(0)
    every = every[~np.isnan(every)]
    low, high = bootstrap_median(every)
    estimate = float(np.median(every)) if every.size else math.nan
    return Verdict(combine([t.word for t in tested], a, b), tested, estimate, low, high, int(every.size))
