"""The robustness verdict: does an agent lose less than Q-learning on a perturbed world, seed by seed?

The unit is one trained seed: agent ``a`` and Q-learning trained with the same seed give one
paired difference d = return(a) − return(Q) (equal optimum, so d > 0 is "a loses less"). At each
perturbation level p the differences get rlinf.study.replication's test over the disjoint seed
blocks; "from p = … on" is the smallest level from which every level is robust the same way. The
headline word tests each seed's mean difference over the perturbed levels (p > 0) the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.policy import TIE_RULES
from rlinf.study.replication import Verdict, replicated, seed_blocks
from rlinf.study.robustness import CONVENTIONS, RobustResult

RETURN_OF = {"discounted": "expected_return", "capped": "capped_return"}
"""The measure each return convention compares."""


@dataclass(frozen=True)
class Comparison:
    """Agent ``a`` against baseline ``b`` on one perturbation kind under one return convention."""

    a: str
    b: str
    kind: str
    convention: str
    overall: Verdict
    """Each seed's mean difference over the levels p > 0 (all levels if there is none)."""
    levels: list[tuple[float, Verdict]]
    from_p: float | None
    """Smallest p from which every level is robust-a (None: no such p)."""
    against_p: float | None
    """Smallest p from which every level is robust-b."""

    def sentence(self) -> str:
        """The verdict in words, numbers included: the headline test, then where every level agrees."""
        o = self.overall
        wins = sum(bl.wins for bl in o.blocks)
        losses = sum(bl.losses for bl in o.blocks)
        counted = f"{len(o.blocks)} block{'s' if len(o.blocks) > 1 else ''} of {len(o.blocks[0].seeds)} seeds"
        readings = {
            f"robust-{self.a}": f"{self.a} loses less than {self.b} on average over p > 0 in {wins}/{o.units} seeds, "
            f"significant in every one of {counted}",
            f"robust-{self.b}": f"{self.a} loses more than {self.b} on average over p > 0 in {losses}/{o.units} "
            f"seeds, significant in every one of {counted}",
            "no-difference": f"no block of {counted} finds a difference between {self.a} and {self.b} "
            f"({wins} seeds better, {losses} worse)",
            "inconclusive": f"the {counted} disagree about {self.a} against {self.b} ({wins} seeds better, "
            f"{losses} worse): inconclusive",
            "too-few": f"too few seeds with a difference to test {self.a} against {self.b} ({wins} better, "
            f"{losses} worse, {counted})",
        }
        words = [f"{self.kind}, {self.convention} return: {readings[o.word]}"]
        if self.from_p is not None:
            words.append(f"at every level from p = {self.from_p:g} on it loses less, in every block")
        if self.against_p is not None:
            words.append(f"at every level from p = {self.against_p:g} on it loses more, in every block")
        return "; ".join(words) + "."

    def as_dict(self) -> dict:
        return {
            "a": self.a,
            "b": self.b,
            "kind": self.kind,
            "convention": self.convention,
            "word": self.overall.word,
            "sentence": self.sentence(),
            "from_p": self.from_p,
            "against_p": self.against_p,
            "overall": self.overall.as_dict(),
            "levels": [{"p": p, **v.as_dict()} for p, v in self.levels],
        }


def compare(result: RobustResult, a: str, b: str, kind: str, convention: str) -> Comparison:
    """Agent ``a`` against ``b`` on ``kind``, tested over the result's disjoint seed blocks."""
    c = result.config
    measure = RETURN_OF[convention]
    d = result.metric(a, kind, measure) - result.metric(b, kind, measure)  # [seeds, ps]
    blocks = [np.asarray(block) - c.seed for block in seed_blocks(c.seed, c.seeds, c.replicates)]

    def tested(values: np.ndarray) -> Verdict:
        return replicated([([int(s) for s in i + c.seed], values[i]) for i in blocks], a, b)

    ps = np.asarray(c.ps)
    perturbed = ps > 0 if np.any(ps > 0) else np.ones(ps.size, dtype=bool)
    levels = [(float(p), tested(d[:, j])) for j, p in enumerate(ps)]
    return Comparison(
        a, b, kind, convention, tested(d[:, perturbed].mean(axis=1)), levels,
        _from(levels, f"robust-{a}"), _from(levels, f"robust-{b}"),
    )  # fmt: skip


def _from(levels: list[tuple[float, Verdict]], word: str) -> float | None:
    """The smallest p from which every level's word is ``word``."""
    start = None
    for p, verdict in levels:
        if verdict.word != word:
            start = None
        elif start is None:
            start = p
    return start


def comparisons(result: RobustResult, ties: str, convention: str) -> list[Comparison]:
    """Every soft agent and SARSA (read with ``ties``) against Q-learning (read with ``ties``), per kind."""
    if ties not in TIE_RULES or convention not in CONVENTIONS:
        raise ValueError(f"ties must be one of {TIE_RULES} and convention one of {CONVENTIONS}")
    names = [x.name for x in result.agents]
    base = f"q-{ties}"
    challengers = [n for n in names if n.startswith("soft-")] + [f"sarsa-{ties}"]
    return [compare(result, a, base, kind, convention) for kind in result.config.kinds for a in challengers]


def verdict_json(result: RobustResult) -> dict:
    """The whole verdict, for ``rlinf robust --json``: every tie rule and convention."""
    c = result.config
    return {
        "env": c.env,
        "seeds": c.seeds,
        "replicates": c.replicates,
        "first_seed": c.seed,
        "unit": "one trained seed (agent and baseline trained with the same seed)",
        "difference": "return(a) - return(b) in the perturbed world; > 0: a loses less",
        "comparisons": [
            cmp.as_dict()
            for ties in TIE_RULES
            for convention in CONVENTIONS
            for cmp in comparisons(result, ties, convention)
        ],
    }
