"""The theory page's answer in one sentence: does the soft-optimal policy wander at this β, by
how much, and what the one-step bargain (entropy bonus against step cost) says about it."""

from __future__ import annotations

from rlinf.core.numbers import fmt
from rlinf.study.sweep import StepBalance

WANDERS = 2.0
"""An expected episode over this many times the hard-optimal one's counts as wandering (the same
"within twice the shortest path" the page's curves mark)."""


def headline(beta: float, length: float | None, hard_length: float, bal: StepBalance) -> str:
    """``length``: the exact soft-optimal policy's expected episode length (None: it never ends)."""
    bargain = (
        f"a uniformly random step earns log {bal.n_actions} = {bal.entropy_bonus:.3f} nats of entropy for a cost "
        f"of {-beta * bal.step_reward:.3f}"
    )
    if length is None:
        return f"At β = {beta:g} the soft-optimal policy never reaches the goal: {bargain}."
    verb = "wanders" if length > WANDERS * hard_length else "walks almost straight to the goal"
    return (
        f"At β = {beta:g} the soft-optimal policy {verb}: its episode lasts {fmt(length)} steps on average, "
        f"against the shortest path's {fmt(hard_length)}; {bargain}."
    )
