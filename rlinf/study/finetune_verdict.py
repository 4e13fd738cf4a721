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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlinf.study.replication import Verdict, replicated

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
            **{arm: _num(self.medians[arm]) for arm in ARMS},
            "units": self.verdict.units,
            "tie_decided_pairs": self.tie_decided,
            "pairs": self.pairs,
            "vs_scratch": {
                arm: {"word": v.word, "blocks": [_block(b) for b in v.blocks]} for arm, v in self.vs_scratch.items()
            },
        }
        if self.other_rule is not None:
            out["other_rule"] = {"word": self.other_rule.word, "blocks": [_block(b) for b in self.other_rule.blocks]}
        return out


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _block(b) -> dict:
    return {"seeds": b.seeds, "p": b.p, "word": b.word, "wins": b.wins, "losses": b.losses, "ties": b.ties}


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
    """Hard- vs soft-pretrained by agent, replicated; each pretraining against scratch; the medians."""
    main = paired_by_agent(runs, "hard-pretrained", "soft-pretrained", blocks, FASTER)
    again = None if other is None else paired_by_agent(other, "hard-pretrained", "soft-pretrained", blocks, FASTER)
    word = main.word if again is None or again.word == main.word else "inconclusive"
    left_out = decided(runs, ("hard-pretrained", "soft-pretrained"))
    scratch = {
        arm: paired_by_agent(runs, "scratch", start, blocks, VS_SCRATCH)
        for arm, start in ARMS.items()
        if arm != "scratch"
    }
    medians = {arm: censored_median(runs.episodes[start].ravel()) for arm, start in ARMS.items()}
    return LearnerVerdict(learner, main, word, int(left_out.sum()), int(left_out.size), medians, scratch, again)


def sentence(v: LearnerVerdict, name: str, rule: str | None, other_rule: str | None, episodes) -> str:
    """The verdict in words: the word, each block's numbers, the estimate, what was left out, scratch."""
    blocks = "; ".join(
        f"seeds {b.seeds[0]}–{b.seeds[-1]}: soft faster for {b.wins}, hard for {b.losses}, tied {b.ties} "
        f"(sign test p = {b.p:.2g}: {b.word})"
        for b in v.verdict.blocks
    )
    how = f" (policy read by {rule})" if rule else " (softmax: no tie rule)"
    text = (
        f"{name}{how}: {v.word}. Per pretrained agent, the median over its goals of hard − soft episodes to "
        f"reach and hold; {blocks}; estimate {_fmt(v.verdict.estimate)} episodes, 95% bootstrap interval over "
        f"{v.verdict.units} agents [{_fmt(v.verdict.low)}, {_fmt(v.verdict.high)}]"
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
    slower = [ARMS[a] for a, s in v.vs_scratch.items() if s.word == "robust-scratch-faster"]
    faster = [ARMS[a] for a, s in v.vs_scratch.items() if s.word == "robust-pretrained-faster"]
    if slower:
        text += f"; {' and '.join(slower)} fine-tuning is slower than learning from scratch (robust over every block)"
    if faster:
        text += f"; {' and '.join(faster)} fine-tuning is faster than learning from scratch (robust over every block)"
    rest = [a for a in v.vs_scratch if ARMS[a] not in slower + faster]
    for a in rest:
        by_median = "slower" if m[a] > m["scratch"] else "faster" if m[a] < m["scratch"] else "as fast"
        text += (
            f"; by the medians {ARMS[a]} fine-tuning is {by_median} than learning from scratch "
            f"(tested by agent, block by block: {v.vs_scratch[a].word})"
        )
    return text + "."


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:g}"
