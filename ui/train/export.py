"""Export: the episodes and Q-tables of the runs on screen, as CSV and Parquet downloads."""

from __future__ import annotations

import streamlit as st

from rlinf.core.ids import file_stem
from rlinf.live import LiveRun
from rlinf.store.export import EPISODE_COLUMNS, Q_COLUMNS, concat, to_csv_text
from rlinf.store.parquet import parquet_bytes
from ui import widgets


def export(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Episodes and Q-table CSVs of the chosen runs (all on screen by default, new ones join)."""
    by_id = {r.run_id: r for r in lives}
    ids = widgets.pick_runs(st, "Runs", list(by_id), names, "export-runs")
    chosen = [by_id[i] for i in ids]
    stem = file_stem(ids)  # named after the runs: two downloads never overwrite each other
    c1, c2, c3 = st.columns(3)
    c1.download_button(
        "Download episodes CSV",
        data=lambda: episodes_csv(chosen),
        file_name=f"{stem}-episodes.csv",
        mime="text/csv",
        key="dl-episodes",
        disabled=not chosen,
        on_click="ignore",
    )
    c2.download_button(
        "Download Q-table CSV",
        data=lambda: q_csv(chosen),
        file_name=f"{stem}-qtable.csv",
        mime="text/csv",
        key="dl-q",
        disabled=not chosen,
        on_click="ignore",
    )
    c3.download_button(
        "Download episodes Parquet",
        file_name=f"{stem}-episodes.parquet",
        mime="application/vnd.apache.parquet",
        data=lambda: parquet_bytes(EPISODE_COLUMNS, (r.snapshot().episode_table() for r in chosen)),
        key="dl-episodes-parquet",
        disabled=not chosen,
        on_click="ignore",
    )


def episodes_csv(lives: list[LiveRun]) -> str:
    tables = [r.snapshot().episode_table() for r in lives]
    return to_csv_text(EPISODE_COLUMNS, concat(tables, EPISODE_COLUMNS))


def q_csv(lives: list[LiveRun]) -> str:
    return to_csv_text(Q_COLUMNS, concat([r.snapshot().q_table() for r in lives], Q_COLUMNS))
