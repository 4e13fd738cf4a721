"""Export: the episodes and Q-tables of the runs on screen, as CSV and Parquet downloads under
the one download cap (ui.downloads)."""

from __future__ import annotations

import streamlit as st

from rlinf.core.ids import file_stem
from rlinf.live import LiveRun
from ui import downloads, widgets


def export(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Episodes and Q-table CSVs of the chosen runs (all on screen by default, new ones join)."""
    by_id = {r.run_id: r for r in lives}
    ids = widgets.pick_runs(st, "Runs", list(by_id), names, "export-runs")
    # named after the runs: two downloads never overwrite each other
    downloads.live_exports(st, [by_id[i] for i in ids], file_stem(ids))
