"""The page set-up every page shares: its config and the one sidebar menu (st.page_link).

A classic multipage app (app.py + pages/) with Streamlit's automatic menu turned off
(`client.showSidebarNavigation = false`): each page calls :func:`page` with its ``__file__``
first, so a deep link that arrives first on a fresh server renders the same menu as every other
page. Not ``st.navigation``: with a ``pages/`` folder beside app.py, Streamlit 1.68 serves every
session through its legacy router until some session has called ``st.navigation``, so a deep
link that arrives first would run its page without the router (docs/architecture.md).
"""

from __future__ import annotations

import logging
from pathlib import Path

import streamlit as st

from rlinf.core import settings
from ui import identity, keep

_log = logging.getLogger("rlinf.page")

MENU = {
    "Train": [("app.py", "Train and watch", ":material/directions_run:")],
    "The study": [
        ("pages/theory.py", "Why β = 1 wanders", ":material/functions:"),
        ("pages/beta_sweep.py", "β sweep", ":material/show_chart:"),
        ("pages/inference.py", "Exact vs variational", ":material/casino:"),
        ("pages/dp_steps.py", "Watch the solvers", ":material/footprint:"),
        ("pages/multigoal.py", "Multi-goal exploration", ":material/flag:"),
        ("pages/deep_multigoal.py", "Deep: multi-goal", ":material/hub:"),
        ("pages/finetune.py", "Fine-tuning", ":material/tune:"),
        ("pages/robustness.py", "Robustness", ":material/shield:"),
        ("pages/play.py", "Play the cliff", ":material/sports_esports:"),
        ("pages/class_view.py", "The class", ":material/groups:"),
    ],
    "Runs": [("pages/library.py", "Run library", ":material/folder_open:")],
}
"""Sections of the menu: (script path relative to app.py, title, icon)."""
TITLES = {path: title for entries in MENU.values() for path, title, _ in entries}
_APP_DIR = Path(__file__).resolve().parents[1]
"""The folder of app.py, which MENU's paths start from."""


def page(script: str) -> None:
    """Configure the page whose script is ``script`` (its ``__file__``, listed in MENU by its path
    from app.py's folder) and draw the menu in the sidebar."""
    path = Path(script).resolve().relative_to(_APP_DIR).as_posix()
    # An emoji favicon is drawn in the browser; a :material/...: one is fetched from fonts.gstatic.com.
    st.set_page_config(page_title=f"{TITLES[path]} · rlinf", page_icon="🧭", layout="wide")
    keep.restore()
    try:
        settings.check()
    except settings.SettingError as exc:  # the operator's line goes to the log, the page says what it is
        _log.error("%s", exc)
        st.error("This server is misconfigured (SettingError): its operator finds the line in the server's log.")
        st.stop()
    identity.ensure()  # the browser's runs follow it to every page
    with st.sidebar.container(key="menu"):
        for section, entries in MENU.items():
            st.caption(section)
            for target, title, icon in entries:
                st.page_link(target, label=title, icon=icon)
