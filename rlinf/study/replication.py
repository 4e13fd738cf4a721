"""Replicated verdicts: a paired comparison tested over independent units in disjoint seed blocks.

A study verdict ("soft pretraining fine-tunes faster", "soft Q loses less on a slippery cliff")
is a claim about independent units — one pretrained agent, one trained seed — never about the
several measurements taken of each unit (an agent's four goals). Each unit gives one paired
difference ``d`` (positive: the first arm did better). In every disjoint block of seeds the
differences get a two-sided exact sign test; the verdict is *robust* only when every block is
significant in the same direction; *leans-…* when every block points the same way but not every
block is significant; *no-difference* only when no block is and the test had the power to see a
difference (:data:`POWER_NEEDED` to detect an 80/20 split in every block), *not-detected* when no
block is but that power is lacking ("no evidence", not "evidence of none"); *inconclusive* when
blocks disagree. The estimate is the median difference over all units, with the sign test's own
exact interval (order statistics of the units, coverage ≥ 95%): the word and the interval come
from one statistic. :func:`holm` adjusts a family of verdicts (one learner's several tests).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

SIGNIFICANCE = 0.05
"""Two-sided sign-test level below which a block calls a difference."""

MIN_UNITS = 6
"""Fewest untied units with which a two-sided sign test can reach :data:`SIGNIFICANCE` (2/2⁶ < 0.05)."""

POWER_SPLIT = 0.8
"""The alternative a verdict's power is stated for: the first arm wins 80% of untied units."""
POWER_NEEDED = 0.8
"""Below this power, a verdict that finds nothing says ``not-detected``, not ``no-difference``."""

WORDS = (
    "robust-{a}",
    "robust-{b}",
    "leans-{a}",
    "leans-{b}",
    "no-difference",
    "not-detected",
    "inconclusive",
    "too-few",
)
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
    power: float = math.nan
    """Probability that this block's test calls the right direction if the truth is an 80/20 split."""
    p_adjusted: float | None = None
    """Holm-adjusted p within the family the caller named (None: not adjusted)."""


@dataclass(frozen=True)
class Verdict:
    """Every block agrees (``robust-…``), none calls a difference, they disagree, or too few units."""

    word: str
    blocks: list[Block]
    estimate: float
    low: float
    high: float
    units: int
    power: float = math.nan
    """Probability that every block calls the right direction under an 80/20 split (the product)."""
    coverage: float = math.nan
    """The exact coverage of [low, high] (≥ 0.95; NaN: too few units for any such interval)."""
    adjusted: str = ""
    """How p was adjusted for many tests ("" none, else e.g. "Holm over 4 tests")."""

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


def combine(words: list[str], a: str, b: str, leaning: list[int] | None = None, power: float = 1.0) -> str:
    """The blocks' words as one: robust only if every block calls the same difference; leans when
    every block points the same way (``leaning``: sign of wins − losses per block) without all being
    significant and at least one is; no-difference only with the power to see one, else
    not-detected."""
    if all(w == "too-few" for w in words):
        return "too-few"
    if all(w == a for w in words):
        return f"robust-{a}"
    if all(w == b for w in words):
        return f"robust-{b}"
    if leaning and all(x > 0 for x in leaning) and a in words:
        return f"leans-{a}"
    if leaning and all(x < 0 for x in leaning) and b in words:
        return f"leans-{b}"
    if all(w == "no-difference" for w in words):
        return "no-difference" if power >= POWER_NEEDED else "not-detected"
    return "inconclusive"


def block_power(n: int, split: float = POWER_SPLIT, alpha: float = SIGNIFICANCE) -> float:
    """Probability that a two-sided sign test over ``n`` untied units is significant in the first
    arm's direction when each unit favours that arm with probability ``split``."""
    if n < MIN_UNITS:
        return 0.0
    return float(
        sum(
            math.comb(n, k) * split**k * (1 - split) ** (n - k)
            for k in range(n + 1)
            if k > n - k and sign_test(k, n - k) < alpha
        )
    )


def sign_interval(d: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """(low, high, coverage): the sign test's exact interval for the median of ``d``, the k-th
    smallest and k-th largest unit with k the largest such that P(Bin(n, ½) < k) ≤ (1 − level)/2;
    (NaN, NaN, NaN) when n is too small for any interval to reach ``level``."""
    d = np.sort(np.asarray(d, dtype=np.float64))
    n = d.size
    cdf = np.cumsum([math.comb(n, i) for i in range(n + 1)]) / 2.0**n  # P(Bin ≤ i)
    k = 0
    while k < n and cdf[k] <= (1 - level) / 2:
        k += 1  # P(Bin ≤ k − 1) ≤ tail: the k-th order statistic is a valid lower end
    if k == 0:
        return math.nan, math.nan, math.nan
    return float(d[k - 1]), float(d[n - k]), float(1 - 2 * cdf[k - 1])


def holm(ps: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error ≤ α when each adjusted p is read at α)."""
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out = [0.0] * len(ps)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        out[i] = running
    return out


def holm_family(verdicts: list[Verdict], names: list[tuple[str, str]]) -> list[Verdict]:
    """Each verdict re-worded with Holm-adjusted p: within every block index, the family's tests
    (one per verdict, directions ``names``) are adjusted together, then the words are recombined;
    each block's power is restated at α/m (a lower bound on its power under Holm)."""
    if not verdicts:
        return []
    m = len(verdicts)
    label = f"Holm over {m} tests"
    blocks = [list(v.blocks) for v in verdicts]
    for j in range(min(len(b) for b in blocks)):
        adjusted = holm([b[j].p for b in blocks])
        for i, (a, b_name) in enumerate(names):
            old = blocks[i][j]
            word = block_word(old.wins, old.losses, adjusted[i], a, b_name)
            # power at α/m, Holm's strictest step: a lower bound on the power under Holm
            power = block_power(old.wins + old.losses + old.ties, alpha=SIGNIFICANCE / m)
            blocks[i][j] = replace(old, p_adjusted=adjusted[i], word=word, power=power)
    out = []
    for v, bl, (a, b_name) in zip(verdicts, blocks, names, strict=True):
        power = float(np.prod([x.power for x in bl]))
        word = combine([x.word for x in bl], a, b_name, [int(np.sign(x.wins - x.losses)) for x in bl], power)
        out.append(replace(v, word=word, blocks=bl, adjusted=label, power=power))
    return out


def replicated(blocks: list[tuple[list[int], np.ndarray]], a: str, b: str) -> Verdict:
    """The verdict over ``(seeds, per-unit differences)`` blocks; ``d > 0`` favours direction ``a``.

    Units with ``d == 0`` are ties: they count in no sign test. A block's power counts every unit
    it has (ties included: the design's power, not one that shrinks with the data's ties). A NaN difference (a unit with
    nothing to compare, e.g. one whose pairs a tie rule decides) is dropped before anything.
    """
    tested = []
    for seeds, d in blocks:
        d = np.asarray(d, dtype=np.float64)
        d = d[~np.isnan(d)]
        wins, losses = int((d > 0).sum()), int((d < 0).sum())
        p = sign_test(wins, losses)
        med = float(np.median(d)) if d.size else math.nan
        word = block_word(wins, losses, p, a, b)
        power = block_power(d.size)
        tested.append(Block(list(seeds), wins, losses, int((d == 0).sum()), p, word, med, power))
    every = np.concatenate([np.asarray(d, dtype=np.float64) for _, d in blocks]) if blocks else np.zeros(0)
    every = every[~np.isnan(every)]
    low, high, coverage = sign_interval(every)
    estimate = float(np.median(every)) if every.size else math.nan
    power = float(np.prod([t.power for t in tested])) if tested else 0.0
    leaning = [int(np.sign(t.wins - t.losses)) for t in tested]
    word = combine([t.word for t in tested], a, b, leaning, power)
    return Verdict(word, tested, estimate, low, high, int(every.size), power, coverage)
