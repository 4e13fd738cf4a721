"""Train and watch (the home page of `streamlit run app.py`): start runs, stream their curves,
draw what they learned, tweak them while they train, export them.

Layout only: each section is a module of ui/train (the form, the run table and live view, the
pictures, the tweak panel, the tools, the export); training lives in rlinf.live, configs in
rlinf.core.config, figures in rlinf.viz.
"""

from __future__ import annotations

import streamlit as st

from rlinf.live import ACTIVE
from ui import guard, menu, server, state
from ui.live_feed import labelled
from ui.text import plain
from ui.train import export, form, live_view, pictures, runs, study, tools, tweak
from ui.train.refresh import PICTURES_EVERY_S, STATUS_EVERY_S, refresh_every

app = st.App(__file__, **server.OPTIONS)
"""The server `streamlit run app.py` starts (Streamlit finds this ASGI app in the file): Streamlit's
own routes, the live feed's (ui.live_feed) and a clean stop (ui.server). Streamlit then runs this
file as the page."""


def main() -> None:
    """The page, run by Streamlit as the script ``__main__`` (importing this file defines ``app`` only)."""
    menu.page(__file__)
    st.title("Standard vs soft Q-learning, trained live")
    st.caption(
        "Soft (maximum-entropy) Q-learning is inference in a graphical model where "
        "p(optimal | s, a) ∝ exp(β·r): β, the reward scale, is an inverse temperature."
    )
    with guard.section("The form"):
        form.new_runs_form()
    if problem := form.start_error():
        st.error(plain(problem))
    if "error" in st.session_state:
        st.error(plain(st.session_state.pop("error")))
    if problem := state.store_problem():
        st.warning(plain(f"Runs are not being saved: {problem}"))
    lives = runs.my_runs()
    active = any(r.status in ACTIVE for r in lives)
    st.session_state["polling"] = active
    st.session_state["page-runs"] = [r.run_id for r in lives]  # what this full run drew
    with st.expander("Curve options", expanded=False), guard.section("Curve options"):
        st.session_state["curve-opts"] = live_view.curve_options()
    st.fragment(run_every=STATUS_EVERY_S if active else None)(live_view.live_view)()
    st.fragment(run_every=refresh_every(study.training(lives), base=study.EVERY_S))(study.captions)()
    if not lives:
        runs.remove_all()  # only stored rows (e.g. after a restart): they can be cleared too
        return
    snaps = [r.snapshot() for r in lives]
    names = labelled(snaps)
    with st.container(border=True, key="pictures"), guard.section("The pictures"):
        st.session_state["pic-opts"] = pictures.picture_options(snaps, names)
        st.fragment(run_every=refresh_every(active, base=PICTURES_EVERY_S))(pictures.pictures)()
    runs.remove_all()
    mine = [r for r in lives if state.controls(r.run_id)]
    sections = [
        ("tweak", "Tweak a running run (β, ε, α, speed)", lambda: tweak.tweak(mine, names)),
        ("edit", "Edit the world while it learns", lambda: tools.edit_grid(mine, names)),
        ("watch", "Watch the agent", lambda: tools.watch(snaps, names)),
        ("exact", "Check against the exact solution", lambda: tools.exact(snaps, names)),
    ]
    for key, title, draw in sections:  # lazy: a closed section costs the page nothing
        section = st.expander(title, key=f"open-{key}", on_change="rerun")
        with section, guard.section(title):
            if section.open:
                draw()
    with st.expander("Export CSV", expanded=True), guard.section("Export"):
        export.export(lives, names)


if __name__ == "__main__":
    main()
