"""One colour per run for the whole session: the same in every chart, picture and table, and
the same as its owner's page draws it in, where that colour is free here."""

from __future__ import annotations

import streamlit as st

from rlinf.viz.plots import run_color
from ui import state


def run_colors(run_ids: list[str]) -> dict[str, str]:
    """Each run's colour, distinct from every other run shown: a run keeps its colour while it is
    on screen; a new run takes its owner's colour if this page has it free (a viewer of a
    ``?run=`` link sees the run as its owner does), else the first free one. The owner's page
    records the colour it gives each of its live runs (LiveRun.palette_index)."""
    given: dict[str, int] = st.session_state.setdefault("_run_colors", {})
    for run_id in list(given):
        if run_id not in run_ids:
            del given[run_id]
    mgr = state.manager()
    for run_id in run_ids:
        live = mgr.get(run_id)
        if run_id not in given:
            taken = set(given.values())
            hint = None if live is None or state.controls(run_id) else live.palette_index
            free = next(i for i in range(len(taken) + 1) if i not in taken)
            given[run_id] = hint if hint is not None and hint not in taken else free
        if live is not None and state.controls(run_id):
            live.palette_index = given[run_id]
    return {run_id: run_color(given[run_id]) for run_id in run_ids}
