"""The live view: the run table and the run lines and curves (kept live by the feed,
ui.live_feed), in a fragment rerun on a status change and on a slow timer."""

from __future__ import annotations

import streamlit as st

from rlinf.core.config import MAX_EPISODES
from rlinf.core.errors import UserError
from rlinf.live import ACTIVE, LiveRun, Snapshot
from rlinf.viz import figures
from ui import colors, guard, live_feed, live_figures, number_fields, state, widgets
from ui.keep import keep
from ui.live_feed import labelled
from ui.text import plain
from ui.train.refresh import interval
from ui.train.runs import my_runs, run_table, stored_runs

CURVES_TITLE = "Live runs and learning curves"
"""The frame's accessible name (Streamlit would name it by its component)."""


def curve_options() -> figures.CurveOptions:
    """How curves are smoothed, summarised, scaled and zoomed (kept across pages)."""
    opts = widgets.curve_options("train")
    c1, c2 = st.columns(2)
    y_scale = c1.segmented_control(
        "Return axis",
        figures.Y_SCALES,
        key=keep("train-yscale", "auto"),
        help="auto: symlog when one run's returns reach 30× another's, "
        "so a wandering soft agent and Q-learning stay readable",
    )
    recent = number_fields.field(
        c2, "Show the last N episodes (0 = all)", "train-recent", 0, f"0..{MAX_EPISODES:,}", step=100.0
    )
    try:
        recent = number_fields.whole("last N episodes", recent, 0, MAX_EPISODES)
    except UserError as exc:
        st.error(plain(f"{exc}; showing all"))
        recent = 0
    return figures.CurveOptions(**{**opts.__dict__, "y_scale": y_scale or "auto", "recent": int(recent) or None})


def live_panel(lives: list[LiveRun], snaps: list[Snapshot], palette: dict[str, str]) -> None:
    """The run lines and the curves, drawn now and then kept live by the frame itself: it asks the
    live feed for them at the interval the feed names, and asks for a rerun of this fragment
    when a run's status changes (the run table's buttons follow the status)."""
    opts = st.session_state.get("curve-opts", figures.CurveOptions())
    mgr, started_at = state.manager(), st.session_state.get("started_at")
    ids = [r.run_id for r in lives]
    feed = live_feed.Feed(ids, mgr, palette, opts, lambda active: interval(active, mgr, started_at))
    token = st.session_state.setdefault("feed-token", live_feed.new_token())
    live_feed.publish(token, feed)
    now = live_feed.view(snaps, feed)
    lines = {"url": live_feed.PATH, "token": token, "every": now["every"], "runs": now["runs"]}
    live_figures.show(now["figures"], key="curves", title=CURVES_TITLE, feed=lines)
    st.caption("Dotted lines mark where a run's β, ε or α changed or its world was edited (hover for what).")


def live_view() -> None:
    """Everything the run table shows; rerun on a status change and on a slow timer (the run
    lines and curves refresh on their own, ui.live_feed)."""
    lives = my_runs()
    snaps = [r.snapshot() for r in lives]
    if [r.run_id for r in lives] != st.session_state.get("page-runs") or (
        not st.session_state.get("polling") and any(s.status in ACTIVE for s in snaps)
    ):  # a run removed, continued or started here: the pictures, tweaks and export follow it
        st.rerun(scope="app")
    table = st.container()  # one element above the live frame: the frame keeps its place as runs come and go
    with table:
        earlier = stored_runs({r.run_id for r in lives})
    if not snaps:
        live_feed.withdraw(st.session_state.get("feed-token", ""))  # the token serves nothing now
        if not earlier:
            table.info("No runs yet: choose what to train above and press Start, or run one of the study's figures.")
        # the frame, empty (0 px high), loaded with the page: a first Start only hands it its runs
        live_figures.show([], key="curves", title=CURVES_TITLE)
        return
    names, palette = labelled(snaps), colors.run_colors([s.run_id for s in snaps])
    with table, guard.section("The run table"):
        run_table(lives, snaps, names)
    with guard.section("The curves"):
        live_panel(lives, snaps, palette)
    if st.session_state.get("polling") and not any(s.status in ACTIVE for s in snaps):
        st.session_state["polling"] = False
        st.rerun(scope="app")  # stop polling: the next full run builds the fragment without a timer
