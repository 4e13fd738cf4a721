"""The robustness verdict: does an agent lose less than Q-learning on a perturbed world, seed by seed?

The unit is one trained seed: agent ``a`` and Q-learning trained with the same seed give one
paired difference d = return(a) − return(Q) (equal optimum, so d > 0 is "a loses less"). At each
perturbation level p the differences get rlinf.study.replication's test over the disjoint seed
blocks; "from p = … on" is the smallest level from which every level is robust the same way. The
headline word tests each seed's mean difference over the perturbed levels (p > 0) the same way.

Seeds are independent draws of a learner's outcome, but a learner that lands on *one* policy in
every seed has no randomness left to test: when both agents learned a single policy over the
compared seeds, the comparison is an exact property of their fixed points (``unit: "exact"``,
words ``exact-challenger-better`` / ``exact-q-better`` / ``exact-equal``, no p-value). Otherwise
the sign test runs over the seeds, where seeds whose two policies give the same return count as
ties and test nothing.

A policy that never finishes is not robust, however the discounted measure scores its loop: by
default only seeds where both agents' policies reach the goal (probability ≥ REACHES_GOAL at the
smallest p) are compared, and the others are counted (``excluded``); ``policies="all"`` compares
every seed.

Two readings of "loses less", because they can disagree: ``level`` compares the returns in the
perturbed world; ``change`` compares how far each agent's return moves from its own p = 0 value
(d = [return_a(p) − return_a(0)] − [return_Q(p) − return_Q(0)]), so an agent that is worse on
the training world but degrades more slowly counts as the more robust one.
"""

from __future__ import annotations

import math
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
POLICIES = ("goal-reaching", "all")
"""Compare only seeds whose policies both reach the goal (the default), or every seed."""
EXACT_WORDS = ("exact-challenger-better", "exact-q-better", "exact-equal")
"""The words of a comparison between two fixed points: no test, one exact difference."""
EXACT_TOL = 1e-9
"""An exact difference smaller than this is equality (a rounding residue, not a difference)."""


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
    """Smallest p from which every level says a loses less (None: no such p)."""
    against_p: float | None
    """Smallest p from which every level says a loses more."""
    unit: str = "seed"
    """"exact" (both agents learned one policy over the compared seeds) or "seed"."""
    distinct_policies: dict[str, int] | None = None
    """Distinct policies each agent learned over the compared seeds."""
    reaches_goal: dict[str, float] | None = None
    """Each agent's share of all seeds whose policy reaches the goal."""
    excluded: int = 0
    """Seeds left out because one of the two policies does not reach the goal."""
    seeds: int = 0
    """Seeds in the result (compared + excluded)."""
    policies: str = "goal-reaching"

    def sentence(self) -> str:
        """The verdict in words, numbers included: the headline, then where every level agrees."""
        change = ", change from each agent's own p = 0" if self.reading == "change" else ""
        head = f"{self.kind}, {self.convention} return{change}: "
        words = [head + (self._exact() if self.unit == "exact" else self._tested())]
        if self.from_p is not None:
            words.append(f"at every level from p = {self.from_p:g} on it loses less" + self._every())
        if self.against_p is not None:
            words.append(f"at every level from p = {self.against_p:g} on it loses more" + self._every())
        if self.excluded:
            shares = ", ".join(f"{k} {v:.0%}" for k, v in (self.reaches_goal or {}).items())
            words.append(
                f"{self.excluded} of {self.seeds} seeds left out: a policy there does not reach the goal "
                f"(seeds reaching it: {shares})"
            )
        return "; ".join(words) + "."

    def _every(self) -> str:
        return "" if self.unit == "exact" else ", in every block"

    def _exact(self) -> str:
        o = self.overall
        how = {
            "exact-challenger-better": f"{self.a} loses less than {self.b} on average over p > 0",
            "exact-q-better": f"{self.a} loses more than {self.b} on average over p > 0",
            "exact-equal": f"{self.a} and {self.b} lose the same on average over p > 0",
        }[o.word]
        n = self.seeds - self.excluded
        return (
            f"{how} (difference {o.estimate:+.4g}); exact: each learned one policy in all {n} compared seeds, so "
            "this is one comparison of two fixed points, not a test over seeds"
        )

    def _tested(self) -> str:
        o = self.overall
        if not o.blocks:
            return f"no seed where both {self.a} and {self.b} reach the goal: nothing to compare"
        wins = sum(bl.wins for bl in o.blocks)
        losses = sum(bl.losses for bl in o.blocks)
        counted = f"{len(o.blocks)} block{'s' if len(o.blocks) > 1 else ''} of {len(o.blocks[0].seeds)} seeds"
        distinct = ", ".join(f"{k} {v}" for k, v in (self.distinct_policies or {}).items())
        readings = {
            f"robust-{self.a}": f"{self.a} loses less than {self.b} on average over p > 0 in {wins}/{o.units} seeds, "
            f"significant in every one of {counted}",
            f"robust-{self.b}": f"{self.a} loses more than {self.b} on average over p > 0 in {losses}/{o.units} "
            f"seeds, significant in every one of {counted}",
            f"leans-{self.a}": f"{self.a} loses less than {self.b} on average over p > 0 in {wins}/{o.units} seeds, "
            f"in every one of {counted} more often than not, but not significantly in all: it leans that way",
            f"leans-{self.b}": f"{self.a} loses more than {self.b} on average over p > 0 in {losses}/{o.units} seeds, "
            f"in every one of {counted} more often than not, but not significantly in all: it leans that way",
            "no-difference": f"no block of {counted} finds a difference between {self.a} and {self.b} "
            f"({wins} seeds better, {losses} worse; power {o.power:.0%} to see an 80/20 split)",
            "not-detected": f"no block of {counted} finds a difference between {self.a} and {self.b} "
            f"({wins} seeds better, {losses} worse), but with power {o.power:.0%} to see an 80/20 split one could "
            "be missed: not detected",
            "inconclusive": f"the {counted} disagree about {self.a} against {self.b} ({wins} seeds better, "
            f"{losses} worse): inconclusive",
            "too-few": f"too few seeds with a difference to test {self.a} against {self.b} ({wins} better, "
            f"{losses} worse, {counted})",
        }
        text = readings[o.word]
        return text + (f" (distinct policies: {distinct})" if distinct else "")

    def as_dict(self) -> dict:
        return {
            "a": self.a,
            "b": self.b,
            "kind": self.kind,
            "convention": self.convention,
            "reading": self.reading,
            "policies": self.policies,
            "word": self.overall.word,
            "unit": self.unit,
            "distinct_policies": self.distinct_policies,
            "reaches_goal": self.reaches_goal,
            "excluded": self.excluded,
            "sentence": self.sentence(),
            "from_p": self.from_p,
            "against_p": self.against_p,
            "overall": _verdict_dict(self.overall, self.unit),
            "levels": [{"p": p, **_verdict_dict(v, self.unit)} for p, v in self.levels],
        }


def _verdict_dict(v: Verdict, unit: str) -> dict:
    """A verdict as JSON; an exact one carries its difference and no test (no blocks, no p)."""
    if unit == "exact":
        return {"word": v.word, "difference": v.estimate}
    return v.as_dict()


def exact(d: float, a: str, b: str) -> Verdict:
    """The verdict of one exact difference ``d`` (> 0: ``a`` loses less): a word, no test."""
    word = EXACT_WORDS[2] if not abs(d) > EXACT_TOL else EXACT_WORDS[0] if d > 0 else EXACT_WORDS[1]
    return Verdict(word, [], float(d), float(d), float(d), 1)


def compare(
    result: RobustResult,
    a: str,
    b: str,
    kind: str,
    convention: str,
    reading: str = "level",
    policies: str = "goal-reaching",
) -> Comparison:
    """Agent ``a`` against ``b`` on ``kind``: exact when both learned one policy over the compared
    seeds, else tested over the result's disjoint seed blocks."""
    c = result.config
    measure = RETURN_OF[convention]
    d = result.metric(a, kind, measure) - result.metric(b, kind, measure)  # [seeds, ps]
    if reading == "change":
        d = d - d[:, [int(np.argmin(c.ps))]]
    goal = {n: result.reaches_goal(n) for n in (a, b)}
    keep = goal[a] & goal[b] if policies == "goal-reaching" else np.ones(d.shape[0], dtype=bool)
    ids = result.policy_of()
    distinct = {n: int(np.unique(ids[result.names.index(n)][keep]).size) for n in (a, b)}
    ps = np.asarray(c.ps)
    perturbed = ps > 0 if np.any(ps > 0) else np.ones(ps.size, dtype=bool)
    unit = "exact" if distinct[a] == 1 and distinct[b] == 1 else "seed"
    if unit == "exact":
        row = d[int(np.flatnonzero(keep)[0])]
        overall = exact(row[perturbed].mean(), a, b)
        levels = [(float(p), exact(row[j], a, b)) for j, p in enumerate(ps)]
    else:
        d = np.where(keep[:, None], d, np.nan)
        blocks = [np.asarray(block) - c.seed for block in seed_blocks(c.seed, c.seeds, c.replicates)]

        def tested(values: np.ndarray) -> Verdict:
            return replicated([([int(s) for s in i + c.seed], values[i]) for i in blocks], a, b)

        overall = tested(d[:, perturbed].mean(axis=1))
        levels = [(float(p), tested(d[:, j])) for j, p in enumerate(ps)]
        if not keep.any():
            overall = Verdict("too-few", [], math.nan, math.nan, math.nan, 0)
    better, worse = {f"robust-{a}", EXACT_WORDS[0]}, {f"robust-{b}", EXACT_WORDS[1]}
    return Comparison(
        a, b, kind, convention, reading, overall, levels, _from(levels, better), _from(levels, worse), unit,
        distinct, {n: float(goal[n].mean()) for n in (a, b)}, int((~keep).sum()), int(d.shape[0]), policies,
    )  # fmt: skip


def _from(levels: list[tuple[float, Verdict]], words: set[str]) -> float | None:
    """The smallest p from which every level's word is among ``words``."""
    start = None
    for p, verdict in levels:
        if verdict.word not in words:
            start = None
        elif start is None:
            start = p
    return start


def comparisons(
    result: RobustResult,
    ties: str,
    convention: str,
    kinds: Sequence[str] = (),
    reading: str = "level",
    policies: str = "goal-reaching",
) -> list[Comparison]:
    """Every soft agent and SARSA (read with ``ties``) against Q-learning (read with ``ties``), per kind
    (``kinds``, or all the result has)."""
    if ties not in TIE_RULES or convention not in CONVENTIONS or reading not in READINGS or policies not in POLICIES:
        raise ValueError(
            f"ties, convention, reading and policies must be among {TIE_RULES}, {CONVENTIONS}, {READINGS}, {POLICIES}"
        )
    base = f"q-{ties}"
    challengers = [n for n in result.names if n.startswith("soft-")] + [f"sarsa-{ties}"]
    found = []
    for kind in kinds or result.config.kinds:
        key = (ties, convention, kind, reading, policies)
        if key not in result.memo:
            result.memo[key] = [compare(result, a, base, kind, convention, reading, policies) for a in challengers]
        found += result.memo[key]
    return found


def challenger_word(cmp: Comparison) -> str:
    """The comparison's word with the agents' names replaced by their roles (challenger, q)."""
    return cmp.overall.word.replace(cmp.a, "challenger").replace(cmp.b, "q")


def hangs_on(result: RobustResult, kind: str, policies: str = "goal-reaching") -> list[dict[str, str]]:
    """Each challenger's headline word under both tie rules, both return conventions and both
    readings, one row per challenger (``agent`` soft-… or sarsa): where a verdict hangs on them."""
    rows: dict[str, dict[str, str]] = {}
    for reading in READINGS:
        for ties in TIE_RULES:
            for convention in CONVENTIONS:
                for cmp in comparisons(result, ties, convention, (kind,), reading, policies):
                    agent = "sarsa" if cmp.a.startswith("sarsa-") else cmp.a
                    rows.setdefault(agent, {"agent": agent})[f"{reading}: {ties}, {convention}"] = challenger_word(cmp)
    return list(rows.values())


def verdict_json(result: RobustResult) -> dict:
    """The whole verdict, for ``rlinf robust --json``: every reading, tie rule, convention and choice
    of policies, with each agent's distinct policies and goal-reaching share."""
    c = result.config
    return {
        "env": c.env,
        "seeds": c.seeds,
        "replicates": c.replicates,
        "first_seed": c.seed,
        "unit": "one trained seed (agent and baseline trained with the same seed); 'exact' in a comparison where "
        "both agents learned one policy over the compared seeds",
        "difference": "return(a) - return(b) in the perturbed world (reading level), or each one's change from "
        "its own p = 0 return (reading change); > 0: a loses less",
        "distinct_policies": {n: result.distinct_policies(n) for n in result.names},
        "reaches_goal": {n: float(result.reaches_goal(n).mean()) for n in result.names},
        "comparisons": [
            cmp.as_dict()
            for policies in POLICIES
            for reading in READINGS
            for ties in TIE_RULES
            for convention in CONVENTIONS
            for cmp in comparisons(result, ties, convention, reading=reading, policies=policies)
        ],
    }


def shown_agents(result: RobustResult, ties: str) -> list[str]:
    """The agents one tie rule reads: Q-learning and SARSA with ``ties``, and every soft agent."""
    return [x.name for x in result.agents if x.ties in (None, ties)]
