"""One colour per run for the whole session: the same in every chart, picture and table."""

from __future__ import annotations

import streamlit as st

from rlinf.viz.plots import run_color


def run_colors(run_ids: list[str]) -> dict[str, str]:
    """Each run's colour, distinct from every other run shown: a run keeps its colour while it is
    on screen, new runs take the first free one."""
    given: dict[str, int] = st.session_state.setdefault("_run_colors", {})
    for run_id in list(given):
        if run_id not in run_ids:
            del given[run_id]
    for run_id in run_ids:
        if run_id not in given:
            taken = set(given.values())
            given[run_id] = next(i for i in range(len(taken) + 1) if i not in taken)
    return {run_id: run_color(given[run_id]) for run_id in run_ids}
