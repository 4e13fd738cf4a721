"""The robustness result in words a student knows: one headline, a small table, a legend.

Pure functions of a RobustResult: the page lays them out. The headline answers the page's question
(does soft optimality lose less than Q-learning when the world changes?) for one perturbation and
one return convention, under both tie rules of the hard agents, because the tie rule decides some
answers (Q-learning reading ties by first index beats soft β = 10 on slip; with ties split it does
not): such an answer says so in the headline itself.
"""

from __future__ import annotations

from rlinf.core.policy import TIE_RULES
from rlinf.study.robustness.evaluate import RobustResult
from rlinf.study.robustness.verdict import Comparison, comparisons

TIE_WORDS = {"split": "ties split evenly", "first": "first-index ties"}
"""How a student names each tie rule of a greedy policy."""
LEGEND = {
    "q-split / q-first": "Q-learning's greedy policy; equal Q-values split evenly / the first action taken",
    "sarsa-split / sarsa-first": "SARSA's greedy policy, the same two tie rules",
    "soft-bX": "soft Q-learning at β = X, acting by the softmax of β·Q",
    "exact-challenger-better": "every seed learned the same policy for both agents: the agent loses less, exactly",
    "exact-q-better": "the same, and Q-learning loses less, exactly",
    "exact-equal": "the same, and both lose exactly as much",
    "robust-challenger / robust-q": "the agent / Q-learning loses less in every seed block (sign test)",
    "leans-challenger / leans-q": "every block points that way, not every block significantly",
    "no-difference": "no block finds a difference, with 80% power to find an 80/20 split",
    "not-detected": "no block finds a difference, but the power was under 80%",
    "inconclusive": "the seed blocks disagree",
    "too-few": "too few seeds with a difference to test, or none whose policies reach the goal",
    "level / change": "compare the returns / each agent's change from its own return at p = 0",
    "discounted / capped": "E[Σ γᵗ r] at γ = 0.95 / the undiscounted return of an episode cut at the step cap",
}
"""Every code the page shows, spelled out."""

METHOD = (
    "Each seed's policy without exploration (hard: greedy; soft: softmax of β·Q) is evaluated exactly on "
    "perturbed worlds beside each world's exact optimum. Slip: the chosen move is made with probability 1 − p, "
    "else one of the other three (p/3 each). Wind: with probability p the move is replaced by one row down. "
    "Moved start: with probability p the episode starts in a random floor cell. Coverage: the exact discounted "
    "state occupancy."
)
"""How the measurement is made, in one paragraph (under 80 words)."""


def answer_note(result: RobustResult) -> str:
    """What the answer's table counts, and when an answer is exact rather than tested."""
    return (
        f"{len(result.seed_list)} seeds per agent. Seeds whose policy does not reach the goal (probability under "
        "0.99 on the unperturbed world) are left out of each comparison. When every seed of both agents learned "
        "the same policy, the comparison is exact: one difference between two fixed points, not a test over seeds."
    )


def agent_words(name: str) -> str:
    """``soft-b3`` -> "soft Q-learning, β = 3"; ``sarsa-first`` -> "SARSA (first-index ties)"."""
    if name.startswith("soft-b"):
        return f"soft Q-learning, β = {name.removeprefix('soft-b')}"
    algo, ties = name.split("-")
    return f"{'Q-learning' if algo == 'q' else 'SARSA'} ({TIE_WORDS[ties]})"


def phrase(cmp: Comparison) -> str:
    """The comparison's answer as a short phrase about the challenger."""
    word = cmp.overall.word.replace(cmp.a, "challenger").replace(cmp.b, "q")
    if cmp.excluded == cmp.seeds:
        return "never reaches the goal reliably, so it is left out"
    return {
        "exact-challenger-better": "loses less than Q-learning",
        "exact-q-better": "loses more than Q-learning",
        "exact-equal": "loses as much as Q-learning",
        "robust-challenger": "loses less than Q-learning in every seed block",
        "robust-q": "loses more than Q-learning in every seed block",
        "leans-challenger": "leans towards losing less than Q-learning",
        "leans-q": "leans towards losing more than Q-learning",
        "no-difference": "loses about as much as Q-learning",
        "not-detected": "shows no clear difference from Q-learning (too few seeds to be sure)",
        "inconclusive": "shows no clear difference from Q-learning (the seed blocks disagree)",
        "too-few": "shows no clear difference from Q-learning (too few seeds differ)",
    }[word]


def by_rule(result: RobustResult, kind: str, convention: str) -> dict[str, dict[str, Comparison]]:
    """challenger (soft-bX or sarsa) -> tie rule -> its comparison against Q-learning read that way."""
    out: dict[str, dict[str, Comparison]] = {}
    for ties in TIE_RULES:
        for cmp in comparisons(result, ties, convention, (kind,)):
            out.setdefault("sarsa" if cmp.a.startswith("sarsa-") else cmp.a, {})[ties] = cmp
    return out


def headline(result: RobustResult, kind: str, convention: str) -> str:
    """One sentence: each soft agent against Q-learning on ``kind``, the tie rule named where it decides."""
    parts = []
    for agent, rules in by_rule(result, kind, convention).items():
        if agent == "sarsa":
            continue
        said = {ties: phrase(cmp) for ties, cmp in rules.items()}
        name = agent_words(agent)
        if len(set(said.values())) == 1:
            parts.append(f"{name} {said['split']}")
        else:
            parts.append(
                f"{name} {said['split']} when Q-learning's ties are split evenly but {said['first']} with "
                "first-index ties (the tie rule decides)"
            )
    return f"With {kind} ({convention} return): " + "; ".join(parts) + "."


def student_table(result: RobustResult, kind: str, convention: str) -> dict[str, list]:
    """One row per challenger: how many policies its seeds learned, how often they reach the goal,
    and the answer under each tie rule of Q-learning."""
    rows: dict[str, list] = {"agent": [], "different policies learned": [], "seeds reaching the goal": []}
    rows.update({f"against Q-learning, {TIE_WORDS[t]}": [] for t in TIE_RULES})
    for agent, rules in by_rule(result, kind, convention).items():
        first = rules[TIE_RULES[0]]
        rows["agent"].append("SARSA" if agent == "sarsa" else agent_words(agent))
        rows["different policies learned"].append(f"{result.distinct_policies(first.a)} over {first.seeds} seeds")
        rows["seeds reaching the goal"].append(f"{first.reaches_goal[first.a]:.0%}")
        for t in TIE_RULES:
            rows[f"against Q-learning, {TIE_WORDS[t]}"].append(phrase(rules[t]))
    q = "q-" + TIE_RULES[0]
    rows["agent"].append("Q-learning (either tie rule)")
    rows["different policies learned"].append(f"{result.distinct_policies(q)} over {len(result.seed_list)} seeds")
    rows["seeds reaching the goal"].append(f"{result.reaches_goal(q).mean():.0%}")
    for t in TIE_RULES:
        rows[f"against Q-learning, {TIE_WORDS[t]}"].append("the baseline")
    return rows
