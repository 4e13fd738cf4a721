"""The Run library page's table of runs and its overlay of their curves (layout; the rows and
curves come from rlinf.store.catalog)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import streamlit as st

from rlinf.core.history import History
from rlinf.store import catalog
from rlinf.store.runstore import RunRecord, RunStore
from rlinf.viz import figures
from ui import widgets
from ui.text import plain


def name_of(run_id: str, labels_now: dict[str, str]) -> str:
    """A run in pickers and legends: its label as it is now (tweaks included) and its id."""
    return f"{labels_now[run_id]} · {run_id}"


def run_table(rows: list[dict]) -> None:
    frame = pd.DataFrame(
        {
            "Label": [r["label"] for r in rows],
            "Run id": [r["run_id"] for r in rows],
            "Environment": [r["env"] for r in rows],
            "Algorithm": [widgets.ALGO_NAMES.get(r["algo"], r["algo"]) for r in rows],
            "β": [r["beta_shown"] or "—" for r in rows],
            "ε schedule": [r["epsilon"] for r in rows],
            "Seeds": [r["seeds"] for r in rows],
            "Episodes": [r["episodes_done"] for r in rows],
            "of": [r["episodes"] for r in rows],
            "Status": [r["status"] for r in rows],
            "Changes": [r["changes"] for r in rows],
            "Created": [r["created"].astimezone().replace(tzinfo=None) for r in rows],
        }
    )
    st.dataframe(
        frame,
        hide_index=True,
        width="stretch",
        key="lib-table",
        column_config={
            "β": st.column_config.TextColumn(
                help="reward scale of soft Q, each value it had in turn (1→10: tweaked); — for the hard algorithms"
            ),
            "ε schedule": st.column_config.TextColumn(
                help="exploration: start→end (−decay per episode), then any values ε was fixed at by a tweak"
            ),
            "Episodes": st.column_config.NumberColumn(help="episodes every seed has finished"),
            "Changes": st.column_config.TextColumn(help="parameters tweaked while it trained, world edits"),
            "of": st.column_config.NumberColumn(help="episodes per seed the run was set to train"),
            "Created": st.column_config.DatetimeColumn(format="YYYY-MM-DD HH:mm"),
        },
    )


@st.cache_resource(max_entries=16, show_spinner=False)  # each at most OVERLAY_ROWS values
def stored_history(_store: RunStore, db_path: str, run_id: str, version: float, stride: int) -> History:
    """A run's curve (bin means of ``stride`` episodes), read again only when the run changed
    (``version``); shared by every session."""
    return catalog.overlay_history(_store, run_id, stride)


def overlay(store: RunStore, chosen: list[RunRecord], labels_now: dict[str, str]) -> None:
    """The selected runs' learning curves on one chart, each a mean over its seeds with a band."""
    metric = st.radio(
        "Curve", list(figures.METRICS), horizontal=True, key="lib-metric", format_func=lambda m: figures.METRICS[m][1]
    )
    with st.expander("Curve options"):
        opts = replace(widgets.curve_options("lib"), metric=metric)
    stride = catalog.overlay_stride([(r.episodes_done, int(r.config["seeds"])) for r in chosen])
    sources = [
        (name_of(r.run_id, labels_now), stored_history(store, str(store.path), r.run_id, r.updated.timestamp(), stride))
        for r in chosen
    ]
    if all(h.n == 0 for _, h in sources):
        st.info("The selected runs have no saved episodes yet.")
        return
    if missing := [(name, r) for (name, h), r in zip(sources, chosen) if h.n == 0]:  # said, not silently dropped
        bin_size = f"fewer than one bin of {stride:,}"
        why = [
            f"{n} ({f'{r.episodes_done} episodes, {bin_size}' if r.episodes_done else 'nothing saved yet'})"
            for n, r in missing
        ]
        st.info(plain("Not drawn: " + "; ".join(why) + "."))
    fig = figures.curves_figure(sources, opts, title=f"{figures.METRICS[metric][1]}: selected runs")
    if stride > 1:  # a point per bin of `stride` episodes: put it where its episodes are
        for trace in fig.data:
            trace.x = np.asarray(trace.x, dtype=np.float64) * stride
        st.caption(f"Long runs are drawn from means over bins of {stride:,} episodes (smoothing counts bins).")
    st.plotly_chart(fig, key="lib-curves")
