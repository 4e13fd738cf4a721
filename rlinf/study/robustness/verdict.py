"""The robustness verdict: does an agent lose less than Q-learning on a perturbed world, seed by seed?

The unit is one trained seed: agent ``a`` and Q-learning trained with the same seed give one
paired difference d = return(a) − return(Q) (equal optimum, so d > 0 is "a loses less"). At each
perturbation level p the differences get rlinf.study.replication's test over the disjoint seed
blocks; "from p = … on" is the smallest level from which every level is robust the same way. The
headline word tests each seed's mean difference over the perturbed levels (p > 0) the same way.

Two readings of "loses less", because they can disagree: ``level`` compares the returns in the
perturbed world; ``change`` compares how far each agent's return moves from its own p = 0 value
(d = [return_a(p) − return_a(0)] − [return_Q(p) − return_Q(0)]), so an agent that is worse on
the training world but degrades more slowly counts as the more robust one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rlinf.core.policy import TIE_RULES
from rlinf.study.replication import Verdict, replicated, seed_blocks
from rlinf.study.robustness.config import CONVENTIONS
from rlinf.study.robustness.evaluate import RobustResult

RETURN_OF = {"discounted": "expected_return", "capped": "capped_return"}
"""The measure each return convention compares."""
READINGS = ("level", "change")
"""Compare the returns themselves, or each agent's change from its own p = 0 return."""


@dataclass(frozen=True)
class Comparison:
    """Agent ``a`` against baseline ``b`` on one perturbation kind under one return convention."""

    a: str
    b: str
    kind: str
    convention: str
    reading: str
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
        change = ", change from each agent's own p = 0" if self.reading == "change" else ""
        words = [f"{self.kind}, {self.convention} return{change}: {readings[o.word]}"]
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
            "reading": self.reading,
            "word": self.overall.word,
            "sentence": self.sentence(),
            "from_p": self.from_p,
            "against_p": self.against_p,
            "overall": self.overall.as_dict(),
            "levels": [{"p": p, **v.as_dict()} for p, v in self.levels],
        }


def compare(result: RobustResult, a: str, b: str, kind: str, convention: str, reading: str = "level") -> Comparison:
    """Agent ``a`` against ``b`` on ``kind``, tested over the result's disjoint seed blocks."""
    c = result.config
    measure = RETURN_OF[convention]
    d = result.metric(a, kind, measure) - result.metric(b, kind, measure)  # [seeds, ps]
    if reading == "change":
        d = d - d[:, [int(np.argmin(c.ps))]]
    blocks = [np.asarray(block) - c.seed for block in seed_blocks(c.seed, c.seeds, c.replicates)]

    def tested(values: np.ndarray) -> Verdict:
        return replicated([([int(s) for s in i + c.seed], values[i]) for i in blocks], a, b)

    ps = np.asarray(c.ps)
    perturbed = ps > 0 if np.any(ps > 0) else np.ones(ps.size, dtype=bool)
    levels = [(float(p), tested(d[:, j])) for j, p in enumerate(ps)]
    return Comparison(
        a, b, kind, convention, reading, tested(d[:, perturbed].mean(axis=1)), levels,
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


def comparisons(
    result: RobustResult, ties: str, convention: str, kinds: Sequence[str] = (), reading: str = "level"
) -> list[Comparison]:
    """Every soft agent and SARSA (read with ``ties``) against Q-learning (read with ``ties``), per kind
    (``kinds``, or all the result has)."""
    if ties not in TIE_RULES or convention not in CONVENTIONS or reading not in READINGS:
        raise ValueError(f"ties, convention and reading must be among {TIE_RULES}, {CONVENTIONS}, {READINGS}")
    names = [x.name for x in result.agents]
    base = f"q-{ties}"
    challengers = [n for n in names if n.startswith("soft-")] + [f"sarsa-{ties}"]
    found = []
    for kind in kinds or result.config.kinds:
        key = (ties, convention, kind, reading)
        if key not in result.memo:
            result.memo[key] = [compare(result, a, base, kind, convention, reading) for a in challengers]
        found += result.memo[key]
    return found


def hangs_on(result: RobustResult, kind: str) -> list[dict[str, str]]:
    """Each challenger's headline word under both tie rules, both return conventions and both
    readings, one row per challenger (``agent`` soft-… or sarsa): where a verdict hangs on them."""
    rows: dict[str, dict[str, str]] = {}
    for reading in READINGS:
        for ties in TIE_RULES:
            for convention in CONVENTIONS:
                for cmp in comparisons(result, ties, convention, (kind,), reading):
                    agent = "sarsa" if cmp.a.startswith("sarsa-") else cmp.a
                    word = cmp.overall.word.replace(cmp.a, "challenger").replace(cmp.b, "q")
                    rows.setdefault(agent, {"agent": agent})[f"{reading}: {ties}, {convention}"] = word
    return list(rows.values())


def verdict_json(result: RobustResult) -> dict:
    """The whole verdict, for ``rlinf robust --json``: every reading, tie rule and convention."""
    c = result.config
    return {
        "env": c.env,
        "seeds": c.seeds,
        "replicates": c.replicates,
        "first_seed": c.seed,
        "unit": "one trained seed (agent and baseline trained with the same seed)",
        "difference": "return(a) - return(b) in the perturbed world (reading level), or each one's change from "
        "its own p = 0 return (reading change); > 0: a loses less",
        "comparisons": [
            cmp.as_dict()
            for reading in READINGS
            for ties in TIE_RULES
            for convention in CONVENTIONS
            for cmp in comparisons(result, ties, convention, reading=reading)
        ],
    }


def shown_agents(result: RobustResult, ties: str) -> list[str]:
    """The agents one tie rule reads: Q-learning and SARSA with ``ties``, and every soft agent."""
    return [x.name for x in result.agents if x.ties in (None, ties)]


def mechanism(result: RobustResult, kind: str, convention: str, ties: str) -> str:
    """Does wider coverage go with losing less? Across agents (descriptive, not a test): each
    agent's mean regret over p > 0 beside its coverage on the training world (p = 0)."""
    names = shown_agents(result, ties)
    ps = np.asarray(result.config.ps)
    perturbed = ps > 0 if np.any(ps > 0) else np.ones(ps.size, dtype=bool)
    regret_of = "regret" if convention == "discounted" else "capped_regret"
    regret = np.array([result.metric(n, kind, regret_of)[:, perturbed].mean() for n in names])
    regret[np.abs(regret) < 1e-9] = 0.0  # an exact tie with the optimum, not a rounding residue
    base = int(np.argmin(ps))
    entropy = np.array([result.metric(n, kind, "occupancy_entropy")[:, base].mean() for n in names])
    distance = np.array([result.metric(n, kind, "cliff_distance")[:, base].mean() for n in names])
    best, widest, farthest = names[int(regret.argmin())], names[int(entropy.argmax())], names[int(distance.argmax())]
    rho_cov, rho_far = _spearman(entropy, -regret), _spearman(distance, -regret)
    lines = [
        f"On {kind} ({convention} return, hard agents' ties {ties}), the agent that loses least over p > 0 is "
        f"{best} (mean regret {regret.min():.3g}); the widest coverage on the training world (occupancy "
        f"entropy at p = {ps[base]:g}) is {widest}'s ({entropy.max():.3g} nats); the farthest from the cliff is "
        f"{farthest}'s ({distance.max():.3g} cells).",
        f"Across these {len(names)} agents, the rank correlation of losing less with coverage entropy is "
        f"{rho_cov:+.2f} and with distance from the cliff {rho_far:+.2f} (descriptive, agents are not units).",
    ]
    if best == widest and rho_cov > 0.5:
        lines.append("Here the measurement agrees with the study: the widest-covering agent is the most robust.")
    elif best == widest:
        lines.append(
            "Here the measurement supports the claim only in part: the widest-covering agent is the most robust, "
            "but coverage does not order the others."
        )
    else:
        lines.append(
            "Here the measurement does not support 'better robustness due to wider coverage of states': the most "
            "robust agent is not the widest-covering one."
        )
    return " ".join(lines)


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties); 0 when either side is constant."""

    def ranks(v: np.ndarray) -> np.ndarray:
        order = np.argsort(v, kind="stable")
        r = np.empty(v.size)
        r[order] = np.arange(v.size, dtype=np.float64)
        for value in np.unique(v):
            r[v == value] = r[v == value].mean()
        return r

    rx, ry = ranks(np.asarray(x, float)), ranks(np.asarray(y, float))
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])
