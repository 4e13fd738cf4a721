"""The β sweep in words, from its numbers: one headline that answers the page's question (does
soft Q reach hard optimality as β grows?), then the measurement in paragraphs a student reads."""

from __future__ import annotations

from rlinf.core import stats
from rlinf.core.numbers import fmt
from rlinf.study.closing import sweep_closing
from rlinf.study.sweep import SweepResult


def headline(r: SweepResult) -> str:
    """The answer in one sentence: from which β on trained soft Q (within 10 %) and the exact soft
    policy (within 1 %) reach the hard level, or that this grid never gets there."""
    reach, exact = r.first_beta_reaching_hard(), r.first_beta_exact_reaching_hard()
    trained = (
        f"Trained soft Q reaches Q-learning's final return (within 10%) from β = {reach:g} on"
        if reach is not None
        else "Trained soft Q never comes within 10% of Q-learning's final return on this grid"
    )
    exact_says = (
        f"the exact soft policy reaches the hard optimum (within 1%) from β = {exact:g} on"
        if exact is not None
        else "nor does the exact soft policy come within 1% of the hard optimum"
        if reach is None
        else "but the exact soft policy never comes within 1% of the hard optimum"
    )
    joint = "; " if exact is not None else ", " if reach is None else " "
    return f"{trained}{joint}{exact_says} ({r.env}, {r.base.seeds} seeds × {r.base.episodes:,} episodes)."


def measured(r: SweepResult) -> list[str]:
    """How it was measured and what each level is: short paragraphs, the set-up first."""
    mean, lo, hi = r.summary("return")
    hard, hard_lo, hard_hi = r.hard_summary("return")
    i_small, i_big = int(r.betas.argmin()), int(r.betas.argmax())
    cut = r.truncated.mean(axis=0)
    one = r.base.seeds == 1  # a band over one seed is no interval: say so instead of [x, x]

    def span(i: int | None = None) -> str:
        if one:
            return ""
        low, high = (hard_lo, hard_hi) if i is None else (lo[i], hi[i])
        return f" [{fmt(low)}, {fmt(high)}]"

    setup = (
        f"Measured on {r.env}, {r.base.seeds} seeds × {r.base.episodes} episodes per configuration, "
        f"final value = mean of the last {r.tail} episodes, "
        + ("one seed: no interval." if one else f"bands = {stats.BAND_LABELS[r.band]}.")
    )
    levels = (
        f"Q-learning's final return: {fmt(hard)}{span()}. Soft Q at β = {r.betas[i_small]:g}: "
        f"{fmt(mean[i_small])}{span(i_small)}, {cut[i_small]:.0%} of its final episodes cut at the "
        f"{r.max_steps:,}-step cap; at β = {r.betas[i_big]:g}: {fmt(mean[i_big])}{span(i_big)}. "
        f"The exact hard optimum's expected return is {fmt(r.exact_hard['return'])}."
    )
    return [setup, levels, sweep_closing(r.first_beta_reaching_hard(), r.first_beta_exact_reaching_hard())]
