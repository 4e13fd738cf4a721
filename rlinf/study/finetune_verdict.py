"""The fine-tuning verdict at the level of its independent units, replicated over seed blocks.

One unit is one pretrained seed: its hard- and soft-pretrained agents, fine-tuned towards every
paying goal. Its four (goal) pairs are not four pieces of evidence, so each unit gives one number,
the median over its goals of (hard-pretrained − soft-pretrained) episodes to reach and hold the
threshold (censored runs count as ``episodes + 1``; positive: soft-pretrained was faster), and
:func:`rlinf.study.replication.replicated` tests the units block by block.

Pairs a tie rule decides are left out of every test and counted apart: a Q-learning policy read
by the first-index arg max goes, from a start whose first moves tie exactly (every
scratch agent's Q = 0, most hard-pretrained ones), to the goal of the first tied move at 0
episodes, by construction. The same runs are tested with the policy read by the other tie rule;
when the two rules' words differ the learner's word is "inconclusive".

"Easier to fine-tune" is also measured against learning from scratch: the same per-unit test of
(scratch − pretrained) episodes for each pretraining.

A learner's tests (hard vs soft pretrained under each tie rule read, each pretraining vs scratch)
are one family: their p-values are Holm-adjusted together within every seed block before any block
calls a difference (:func:`rlinf.study.replication.holm_family`). Each verdict states its power to
detect an 80/20 split in every block, and says ``not-detected`` rather than ``no-difference``
while that power is below 0.8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlinf.study.replication import Block, Verdict, holm_family, replicated

FASTER = ("soft-faster", "hard-faster")
"""The directions of hard- vs soft-pretrained: positive differences favour soft."""
VS_SCRATCH = ("pretrained-faster", "scratch-faster")
"""The directions of a pretraining against scratch: positive differences favour the pretraining."""
ARMS = {"scratch": "scratch", "hard_pretrained": "hard-pretrained", "soft_pretrained": "soft-pretrained"}
"""JSON name of each arm -> its start in the condition names."""


@dataclass(frozen=True)
class ArmRuns:
    """One learner's episodes to reach and hold, float[goals, seeds] per start (NaN: censored),
    and which seeds' starts tie exactly under the tie rule read (empty dict: no tie rule)."""

    episodes: dict[str, np.ndarray]
    tied: dict[str, np.ndarray]
    never: float


@dataclass(frozen=True)
class LearnerVerdict:
    """One learner's replicated verdict, its arms' medians and the comparison with scratch."""

    learner: str
    verdict: Verdict
    word: str
    tie_decided: int
    pairs: int
    medians: dict[str, float]
    vs_scratch: dict[str, Verdict]
    other_rule: Verdict | None

    def as_dict(self) -> dict:
        """The JSON shape of ``finetune --json``: ``word``, ``blocks``, ``estimate``/``low``/``high``,
        each arm's median (null: more than half never held), plus what was left out and scratch."""
        out = {
            "word": self.word,
            "blocks": [_block(b) for b in self.verdict.blocks],
            "estimate": _num(self.verdict.estimate),
            "low": _num(self.verdict.low),
            "high": _num(self.verdict.high),
            "interval": "sign test's exact interval for the median (order statistics of the units)",
            "coverage": _num(self.verdict.coverage),
            "power": self.verdict.power,
            "power_to_detect": "an 80/20 split of the units in every block, each block at p < 0.05 after Holm",
            "adjusted": self.verdict.adjusted,
            **{arm: _num(self.medians[arm]) for arm in ARMS},
            "units": self.verdict.units,
            "tie_decided_pairs": self.tie_decided,
            "pairs": self.pairs,
            "vs_scratch": {arm: _test(v) for arm, v in self.vs_scratch.items()},
        }
        if self.other_rule is not None:
            out["other_rule"] = _test(self.other_rule)
        return out


def _test(v: Verdict) -> dict:
    """One test of a learner's family as JSON: its word, blocks, estimate with interval, power."""
    return {
        "word": v.word,
        "blocks": [_block(b) for b in v.blocks],
        "estimate": _num(v.estimate),
        "low": _num(v.low),
        "high": _num(v.high),
        "power": v.power,
        "adjusted": v.adjusted,
    }


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _block(b: Block) -> dict:
    return {
        "seeds": b.seeds,
        "p": b.p,
        "p_holm": b.p_adjusted,
        "word": b.word,
        "wins": b.wins,
        "losses": b.losses,
        "ties": b.ties,
        "power": b.power,
    }


def decided(runs: ArmRuns, starts: tuple[str, ...]) -> np.ndarray:
    """bool[goals, seeds]: pairs where some compared start ties exactly and needs 0 episodes."""
    out = np.zeros(next(iter(runs.episodes.values())).shape, dtype=bool)
    for start in starts:
        if start in runs.tied:
            out |= runs.tied[start][None, :] & (runs.episodes[start] == 0)
    return out


def unit_differences(a: np.ndarray, b: np.ndarray, left_out: np.ndarray, never: float) -> np.ndarray:
    """float[seeds]: per seed, the median over its goals not ``left_out`` of ``a − b`` episodes
    (censored: ``never``); NaN for a seed with every goal left out."""
    d = np.nan_to_num(a, nan=never) - np.nan_to_num(b, nan=never)
    d = np.where(left_out, np.nan, d)
    out = np.full(d.shape[1], np.nan)
    kept = ~np.isnan(d).all(axis=0)
    out[kept] = np.nanmedian(d[:, kept], axis=0)
    return out


def paired_by_agent(runs: ArmRuns, first: str, second: str, blocks: list[range], names: tuple[str, str]) -> Verdict:
    """The replicated test of ``first`` − ``second`` episodes per unit (positive favours ``second``)."""
    d = unit_differences(runs.episodes[first], runs.episodes[second], decided(runs, (first, second)), runs.never)
    offset = blocks[0].start
    return replicated([(list(b), d[b.start - offset : b.stop - offset]) for b in blocks], *names)


def censored_median(e: np.ndarray) -> float:
    """Median of episodes-to-threshold where NaN means "never" (right-censored): inf if more than
    half never got there."""
    values = np.sort(np.nan_to_num(np.asarray(e, dtype=np.float64), nan=math.inf))
    if values.size == 0:
        return math.nan
    mid = values.size // 2
    return float(values[mid]) if values.size % 2 else float(0.5 * (values[mid - 1] + values[mid]))


def learner_verdict(learner: str, runs: ArmRuns, blocks: list[range], other: ArmRuns | None) -> LearnerVerdict:
    """Hard- vs soft-pretrained by agent, replicated; each pretraining against scratch; the medians;
    every test of the learner Holm-adjusted as one family."""
    main = paired_by_agent(runs, "hard-pretrained", "soft-pretrained", blocks, FASTER)
    again = None if other is None else paired_by_agent(other, "hard-pretrained", "soft-pretrained", blocks, FASTER)
    left_out = decided(runs, ("hard-pretrained", "soft-pretrained"))
    scratch = {
        arm: paired_by_agent(runs, "scratch", start, blocks, VS_SCRATCH)
        for arm, start in ARMS.items()
        if arm != "scratch"
    }
    family = [main, *([again] if again else []), *scratch.values()]
    adjusted = holm_family(family, [FASTER] * (1 + (again is not None)) + [VS_SCRATCH] * len(scratch))
    main, again = adjusted[0], (adjusted[1] if again is not None else None)
    scratch = dict(zip(scratch, adjusted[-len(scratch) :], strict=True))
    word = main.word if again is None or again.word == main.word else "inconclusive"
    medians = {arm: censored_median(runs.episodes[start].ravel()) for arm, start in ARMS.items()}
    return LearnerVerdict(learner, main, word, int(left_out.sum()), int(left_out.size), medians, scratch, again)


def sentence(v: LearnerVerdict, name: str, rule: str | None, other_rule: str | None, episodes) -> str:
    """The verdict in words: the word with its power, each block's numbers (Holm-adjusted p), the
    estimate with the sign test's interval, what was left out, scratch."""
    blocks = "; ".join(
        f"seeds {b.seeds[0]}–{b.seeds[-1]}: soft faster for {b.wins}, hard for {b.losses}, tied {b.ties} "
        f"(sign test p = {b.p:.2g}, Holm {_p(b.p_adjusted)}: {b.word})"
        for b in v.verdict.blocks
    )
    how = f" (policy read by {rule})" if rule else " (softmax: no tie rule)"
    text = (
        f"{name}{how}: {v.word} (power {v.verdict.power:.0%} to detect an 80/20 split in every block; "
        f"{v.verdict.adjusted or 'no adjustment'}). Per pretrained agent, the median over its goals of hard − soft "
        f"episodes to reach and hold; {blocks}; estimate {_fmt(v.verdict.estimate)} episodes, sign-test interval "
        f"over {v.verdict.units} agents [{_fmt(v.verdict.low)}, {_fmt(v.verdict.high)}]"
    )
    if v.tie_decided:
        text += (
            f"; {v.tie_decided} of {v.pairs} (goal, seed) pairs left out: an exactly tied start read by the tie "
            "rule reaches that goal at 0 episodes by construction"
        )
    if v.other_rule is not None:
        text += f"; the same runs read by {other_rule}: {v.other_rule.word}"
        if v.other_rule.word != v.verdict.word:
            text += " (the tie rules disagree, hence inconclusive)"
    m = v.medians
    text += (
        f". Median episodes over every (goal, seed) pair: scratch {episodes(m['scratch'])}, hard-pretrained "
        f"{episodes(m['hard_pretrained'])}, soft-pretrained {episodes(m['soft_pretrained'])}"
    )
    for arm, s in v.vs_scratch.items():
        text += f"; {ARMS[arm]} against scratch: {s.word} (tested by agent, power {s.power:.0%})"
    return text + "."


def sentence_lines(v: LearnerVerdict, name: str, rule: str | None, episodes) -> list[str]:
    """The same numbers as :func:`sentence`, one short paragraph per line (a page shows each apart)."""
    how = f" (policy read by {rule})" if rule else " (softmax: no tie rule)"
    lines = [
        f"{name}{how}: {v.word}, power {v.verdict.power:.0%} to detect an 80/20 split in every block "
        f"({v.verdict.adjusted or 'no adjustment'}).",
        *(
            f"Seeds {b.seeds[0]}–{b.seeds[-1]}: soft faster for {b.wins} agents, hard for {b.losses}, tied {b.ties}; "
            f"sign test p = {b.p:.2g}, Holm {_p(b.p_adjusted)}: {b.word}."
            for b in v.verdict.blocks
        ),
        f"Median over {v.verdict.units} agents of hard − soft episodes {_fmt(v.verdict.estimate)}, sign-test "
        f"interval [{_fmt(v.verdict.low)}, {_fmt(v.verdict.high)}].",
    ]
    if v.other_rule is not None:
        lines.append(f"The same runs read by the other tie rule: {v.other_rule.word}.")
    m = v.medians
    lines.append(
        f"Median episodes: scratch {episodes(m['scratch'])}, hard-pretrained {episodes(m['hard_pretrained'])}, "
        f"soft-pretrained {episodes(m['soft_pretrained'])}; against scratch: "
        + ", ".join(f"{ARMS[a]} {t.word}" for a, t in v.vs_scratch.items())
        + "."
    )
    return lines


def _p(p: float | None) -> str:
    return "n/a" if p is None else f"{p:.2g}"


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:g}"
