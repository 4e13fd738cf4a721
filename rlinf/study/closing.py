"""Closing sentences that follow the measurement: a page states the study's conclusion only when
the numbers it just showed reach it, and otherwise says what was measured instead."""

from __future__ import annotations


def sweep_closing(reach: float | None, exact_reach: float | None, tol: float = 0.1, exact_tol: float = 0.01) -> str:
    """The β sweep's last sentence. ``reach``: the smallest β from which on trained soft Q's final
    return is within ``tol``·|Q-learning's| (None: none); ``exact_reach``: the same for the exact
    soft policy against the hard optimum, within ``exact_tol``."""
    if reach is not None:
        return (
            f"Reducing to hard optimality by scaling the rewards, as a curve: from β = {reach:g} on, trained soft "
            f"Q is within {tol:.0%} of Q-learning."
        )
    exact = (
        f"the exact soft policy does reach the hard optimum within {exact_tol:.0%} from β = {exact_reach:g} on, "
        if exact_reach is not None
        else f"nor does the exact soft policy come within {exact_tol:.0%} of the hard optimum, "
    )
    return (
        f"On this grid no β brought trained soft Q within {tol:.0%} of Q-learning's final return; {exact}so "
        "this curve shows the gap, not the reduction to hard optimality: widen β or train longer."
    )
