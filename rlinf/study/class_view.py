"""Human behaviour over a class: players, not one player's episodes, are the units.

The study's "good model for human behaviour" cannot rest on one person's play. Each player who
shares their demonstrations gives one number: the held-out log-likelihood difference per step,
ℓ(soft-optimal) − ℓ(ε-greedy, ties split), each model fitted on the other half of that player's
episodes (rlinf.study.rationality). The class verdict is the project's replicated sign test over
players (rlinf.study.replication), the two blocks being the first and the second half of the
class in the order they shared; each player's own β̂ and verdict are shown beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rlinf.core.demos import DEMO_COLUMNS, Demos
from rlinf.core.mdp import TabularMDP
from rlinf.study.rationality import MIN_UNITS, Comparison, compare
from rlinf.study.replication import Verdict, replicated

DIRECTIONS = ("soft", "eps-greedy")
"""Positive differences favour the soft-optimal model."""


@dataclass(frozen=True)
class Player:
    """One sharing player's fit: who (a number, never a name), β̂ with its interval, their verdict."""

    label: str
    comparison: Comparison

    @property
    def difference(self) -> float:
        return self.comparison.held_out_per_step


def combined(sets: Sequence[Demos]) -> Demos:
    """One player's several sets as one (episodes stay apart: they are keyed by set and episode)."""
    return Demos.from_table({c: np.concatenate([getattr(d, c) for d in sets]) for c in DEMO_COLUMNS})


def players(mdp: TabularMDP, sets: Sequence[Demos], gamma: float = 0.95) -> list[Player]:
    """Each player's demonstrations (one Demos per player, in sharing order) fitted; players with
    fewer than two episodes (nothing to hold out) are left out."""
    out = []
    for i, demos in enumerate(sets):
        c = compare(mdp, demos, gamma)
        if c.n_episodes >= 2:
            out.append(Player(f"player {i + 1}", c))
    return out


def class_verdict(group: Sequence[Player]) -> Verdict:
    """The sign test over players, replicated over the first and second half of the class."""
    half = len(group) // 2
    halves = [list(range(half)), list(range(half, len(group)))]
    return replicated([(h, [group[i].difference for i in h]) for h in halves], *DIRECTIONS)


def headline(group: Sequence[Player], verdict: Verdict, left_out: int = 0) -> str:
    """One sentence answering: does the soft-optimal model explain this class's play better?
    ``left_out``: sharing players with fewer than two episodes (nothing to hold out), said apart."""
    ahead = sum(p.difference > 0 for p in group)
    n = len(group)
    counted = f"{ahead} of {n} player{'s' if n != 1 else ''}" if n else "no player"
    says = {
        "robust-soft": "the soft-optimal model explains the class's play better, in both halves of the class",
        "robust-eps-greedy": "ε-greedy explains the class's play better, in both halves of the class",
        "leans-soft": "the class leans towards the soft-optimal model, but not significantly in both halves",
        "leans-eps-greedy": "the class leans towards ε-greedy, but not significantly in both halves",
        "no-difference": "neither model explains the class's play better (the test could have seen a difference)",
        "not-detected": f"no difference found between the models (power {verdict.power:.0%}: more players needed)",
        "inconclusive": "the two halves of the class disagree: no verdict",
        "too-few": f"too few players to tell (each half needs {MIN_UNITS} players with a difference)",
    }[verdict.word]
    apart = f" ({left_out} more shared fewer than two episodes: left out)" if left_out else ""
    return f"Over {counted} favouring the soft model on held-out play: {says}{apart}."


def table(group: Sequence[Player]) -> dict[str, list]:
    """One row per player: β̂ with its interval, the held-out difference, their own verdict."""
    rows: dict[str, list] = {k: [] for k in ("player", "episodes", "β̂ [95% interval]", "soft − ε-greedy")}
    rows["their own verdict"] = []
    for p in group:
        s = p.comparison.soft
        rows["player"].append(p.label)
        rows["episodes"].append(p.comparison.n_episodes)
        rows["β̂ [95% interval]"].append(f"{s.beta:.3g} [{s.beta_low:.3g}, {s.beta_high:.3g}]")
        d = p.difference
        rows["soft − ε-greedy"].append("n/a" if not math.isfinite(d) else f"{d:+.4f} nats/step")
        rows["their own verdict"].append(p.comparison.replication.word)
    return rows


METHOD = (
    "Each player's episodes are split in two halves; both models are fitted on one half and score "
    "the other, and the per-step difference ℓ(soft) − ℓ(ε-greedy) is that player's one number. "
    "The class verdict is a sign test over players, in the first and in the second half of the class "
    "(in the order they shared); robust only if both halves agree."
)
"""How the class is measured, in one paragraph."""
