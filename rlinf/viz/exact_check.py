"""A learner beside the exact solution of its own world: the Train page's "Check against the
exact solution", as data and words (pure: a Q-table in, pictures and a caption out).

The run is solved with its own conventions (as printed or corrected) and, to show what hangs on
that convention, with the other one too; the policies are judged with no step cap and within
the run's cap, the convention training applies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.exact import evaluate, evaluate_capped, solve
from rlinf.core.mdp import TabularMDP
from rlinf.core.numbers import fmt
from rlinf.viz.figures import AgentPicture, agent_picture

CAP_EVALUATED = 20_000
"""Steps the exact check pushes the episode distribution through (about 0.1-0.2 s): a run's cap
beyond it is judged by the probability of lasting that long."""


@dataclass(frozen=True)
class ExactCheck:
    """The learned and the exact agent in reward units, and what the check measured."""

    method: str
    """"soft" for a learner with a β, else "hard"."""
    learned: AgentPicture
    exact: AgentPicture
    caption: str


def outcomes(mdp: TabularMDP, pi: np.ndarray, cap: int) -> str:
    """Expected return and length of ``pi`` with no step cap and within the run's cap (which
    training applies): a policy that wanders is judged on both sides of that convention."""
    free = evaluate(mdp, pi)
    if free.expected_return is None:
        text = "with no step cap it may never end"
    else:
        text = f"expected return {fmt(free.expected_return)} in {fmt(free.expected_length)} steps with no step cap"
    c = evaluate_capped(mdp, pi, min(cap, CAP_EVALUATED))
    if c.p_cut < 1e-12:
        return text + f"; the run's {cap:,}-step cap cuts no episode"
    if cap > CAP_EVALUATED:
        return text + f"; P(an episode outlasts {CAP_EVALUATED:,} steps) = {c.p_cut:.2g}, the run's cap is {cap:,}"
    return text + (
        f"; within the run's {cap:,}-step cap, {fmt(c.expected_return)} in {fmt(c.expected_length)} steps"
        f" ({c.p_cut:.1%} of episodes cut)"
    )


def exact_check(
    mdp: TabularMDP,
    q: np.ndarray,
    visits: np.ndarray,
    *,
    soft: bool,
    beta: float,
    gamma: float,
    as_printed: bool,
    ties: str,
    cap: int,
) -> ExactCheck:
    """Check the learned Q-table ``q`` (mean over seeds, the learner's own units) against the exact
    solution solved as the run was trained (``as_printed`` or not); ValueError if a solver fails."""
    method = "soft" if soft else "hard"
    sol, other = (solve(mdp, method, beta=beta, gamma=gamma, as_printed=p) for p in (as_printed, not as_printed))
    learned = agent_picture(mdp, q, visits, soft=soft, beta=beta, ties=ties)  # the run's own reading of ties
    exact = agent_picture(mdp, sol.q, visits, soft=soft, beta=beta)
    away = agent_picture(mdp, other.q, visits, soft=soft, beta=beta)
    gap, other_gap = np.nanmax(np.abs(learned.v - exact.v)), np.nanmax(np.abs(learned.v - away.v))
    setting = f"β = {beta:g}, γ = {gamma:g}" if soft else f"γ = {gamma:g}"
    mode = (
        "as printed (the appendix code: V(goal) = log|A| in the soft backup, first-index argmax)"
        if as_printed
        else "corrected (V(goal) = 0, greedy ties split evenly)"
    )
    caption = (
        f"Exact {method} solution ({setting}), {mode}, like this run; {outcomes(mdp, sol.pi, cap)}. "
        f"The learned policy (mean Q over seeds, {'softmax' if soft else 'greedy, ties ' + ties}): "
        f"{outcomes(mdp, learned.pi, cap)}. Largest |V_learned − V_exact| = {gap:.2f} (reward units); "
        f"against the solution {'corrected' if as_printed else 'as printed'} instead: {other_gap:.2f}."
    )
    return ExactCheck(method=method, learned=learned, exact=exact, caption=caption)
