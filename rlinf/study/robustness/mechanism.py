"""The mechanism behind "better robustness (due to wider coverage of states)": what n agents can say.

Across the agents one tie rule reads (Q-learning, SARSA, each soft β) the rank correlation of
losing less (minus the mean regret over p > 0) with coverage on the training world (occupancy
entropy at the smallest p) is described with its n, an approximate 95% interval (Fisher's z with
the Fieller–Hartley–Pearson variance 1.06/(n − 3) for Spearman's ρ) and an exact permutation
p-value. It is computed twice: over every seed, and over the seeds whose policy reaches the goal
only (a policy that loops for ever has a wide "coverage" and a discounted return that rewards the
loop). Agents are not independent units and n is small, so the text never turns ρ into a one-word
verdict unless both intervals exclude 0 on the same side.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from rlinf.core.policy import TIE_RULES
from rlinf.study.robustness.config import CONVENTIONS
from rlinf.study.robustness.evaluate import RobustResult
from rlinf.study.robustness.verdict import shown_agents

Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile."""
PERMUTATIONS = 20_000
"""Random permutations for the p-value when n! is larger (exact enumeration up to n = 8)."""


@dataclass(frozen=True)
class Correlation:
    """Spearman's ρ over ``n`` agents, its approximate 95% interval and exact permutation p."""

    rho: float
    n: int
    low: float
    high: float
    p: float
    agents: tuple[str, ...]

    def words(self) -> str:
        interval = f"95% interval [{self.low:+.2f}, {self.high:+.2f}]" if math.isfinite(self.low) else "no interval"
        return f"{self.rho:+.2f} over n = {self.n} agents ({interval}, permutation p = {self.p:.2g})"

    def as_dict(self) -> dict:
        return {"rho": self.rho, "n": self.n, "low": self.low, "high": self.high, "p": self.p, "agents": self.agents}


def ranks(v: np.ndarray) -> np.ndarray:
    """Ranks 0…n−1, average ranks for ties."""
    v = np.asarray(v, float)
    order = np.argsort(v, kind="stable")
    r = np.empty(v.size)
    r[order] = np.arange(v.size, dtype=np.float64)
    for value in np.unique(v):
        r[v == value] = r[v == value].mean()
    return r


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties); 0 when either side is constant."""
    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def correlation(x: np.ndarray, y: np.ndarray, agents: tuple[str, ...]) -> Correlation:
    """ρ(x, y) with its interval (NaN for n ≤ 3 or a perfect order, where Fisher's z has none) and
    two-sided permutation p (exact for n ≤ 8)."""
    n = len(x)
    rho = spearman(x, y)
    low = high = math.nan
    if n > 3 and abs(rho) < 1 - 1e-9:
        z, se = math.atanh(rho), math.sqrt(1.06 / (n - 3))
        low, high = math.tanh(z - Z95 * se), math.tanh(z + Z95 * se)
    rx, ry = ranks(x), ranks(y)
    if n <= 8:
        shuffles = np.array(list(itertools.permutations(range(n))))
    else:
        rng = np.random.default_rng(0)
        shuffles = np.array([rng.permutation(n) for _ in range(PERMUTATIONS)])
    others = np.array([spearman(rx, ry[s]) for s in shuffles])
    p = float(np.mean(np.abs(others) >= abs(rho) - 1e-12)) if n > 1 else 1.0
    return Correlation(rho, n, low, high, p, agents)


def coverage_table(result: RobustResult, kind: str, convention: str, ties: str, goal_only: bool) -> dict:
    """Per agent (those ``ties`` reads; with ``goal_only`` only its goal-reaching seeds, agents with
    none dropped): mean regret over p > 0, occupancy entropy and cliff distance at the smallest p."""
    ps = np.asarray(result.config.ps)
    perturbed = ps > 0 if np.any(ps > 0) else np.ones(ps.size, dtype=bool)
    base = int(np.argmin(ps))
    regret_of = "regret" if convention == "discounted" else "capped_regret"
    rows: dict[str, dict] = {}
    for name in shown_agents(result, ties):
        seeds = result.reaches_goal(name) if goal_only else np.ones(len(result.seed_list), dtype=bool)
        if not seeds.any():
            continue
        regret = float(result.metric(name, kind, regret_of)[seeds][:, perturbed].mean())
        rows[name] = {
            "regret": 0.0 if abs(regret) < 1e-9 else regret,  # an exact tie with the optimum
            "entropy": float(result.metric(name, kind, "occupancy_entropy")[seeds, base].mean()),
            "distance": float(result.metric(name, kind, "cliff_distance")[seeds, base].mean()),
        }
    return rows


def mechanism_measures(result: RobustResult, kind: str, convention: str, ties: str) -> dict:
    """The correlations of losing less with coverage entropy and with distance from the cliff, over
    every seed (``all``) and over goal-reaching seeds only (``goal_reaching``)."""
    out = {}
    for key, goal_only in (("all", False), ("goal_reaching", True)):
        rows = coverage_table(result, kind, convention, ties, goal_only)
        names = tuple(rows)
        less = -np.array([rows[n]["regret"] for n in names])
        out[key] = {
            "table": rows,
            "coverage": correlation(np.array([rows[n]["entropy"] for n in names]), less, names),
            "distance": correlation(np.array([rows[n]["distance"] for n in names]), less, names),
        }
    return out


def mechanism(result: RobustResult, kind: str, convention: str, ties: str) -> str:
    """Does wider coverage go with losing less? :func:`mechanism_lines` as one paragraph (the CLI's)."""
    return " ".join(mechanism_lines(result, kind, convention, ties))


def mechanism_lines(result: RobustResult, kind: str, convention: str, ties: str) -> list[str]:
    """Does wider coverage go with losing less? The correlation with its n and interval, with and
    without policies that never reach the goal, and what such an n can and cannot say: one short
    paragraph per line (a page shows each apart)."""
    m = mechanism_measures(result, kind, convention, ties)
    rows = m["all"]["table"]
    names = list(rows)
    best = min(names, key=lambda n: rows[n]["regret"])
    widest = max(names, key=lambda n: rows[n]["entropy"])
    every, finishing = m["all"]["coverage"], m["goal_reaching"]["coverage"]
    lines = [
        f"On {kind} ({convention} return, hard agents' ties {ties}), the agent that loses least over p > 0 is "
        f"{best} (mean regret {rows[best]['regret']:.3g}); the widest coverage on the training world is "
        f"{widest}'s ({rows[widest]['entropy']:.3g} nats of occupancy entropy).",
        f"Rank correlation of losing less with coverage: {every.words()} over every seed; "
        f"{finishing.words()} over goal-reaching policies only.",
        f"With distance from the cliff: {m['all']['distance'].words()}.",
    ]
    both = [every, finishing]
    if all(c.n > 3 and c.low > 0 for c in both):
        lines.append("Both intervals lie above 0: here wider coverage goes with losing less, as the study says.")
    elif all(c.n > 3 and c.high < 0 for c in both):
        lines.append("Both intervals lie below 0: here wider coverage goes with losing more, against the study.")
    else:
        lines.append(
            f"With n = {every.n} agents these intervals include 0 (or cannot be drawn): the data cannot say "
            "whether wider coverage is why an agent loses less."
        )
    return lines


def mechanism_json(result: RobustResult) -> list[dict]:
    """Every (kind, convention, tie rule)'s correlations as JSON, over every seed and over
    goal-reaching policies only: ρ, n, the interval, the permutation p and the agents."""
    out = []
    for kind in result.config.kinds:
        for convention in CONVENTIONS:
            for ties in TIE_RULES:
                m = mechanism_measures(result, kind, convention, ties)
                out.append(
                    {
                        "kind": kind,
                        "convention": convention,
                        "ties": ties,
                        **{
                            f"{what}_{seeds}": m[seeds][what].as_dict()
                            for seeds in ("all", "goal_reaching")
                            for what in ("coverage", "distance")
                        },
                    }
                )
    return out
