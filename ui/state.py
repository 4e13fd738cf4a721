"""Process-wide resources (run manager, run store) and the session's list of runs."""

from __future__ import annotations

import os
import threading

import streamlit as st

from rlinf.runs import RunManager, warm_up
from rlinf.store import RunStore, StoreError

MAX_ACTIVE = int(os.environ.get("RLINF_MAX_RUNS", "8"))
"""Server-wide cap on runs training at once (RLINF_MAX_RUNS)."""
WARM_UP_DELAY_S = 2.0
"""The kernel loads (holding the GIL for seconds on a fresh checkout) once the first page is drawn."""
IDLE_TIMEOUT_S = float(os.environ.get("RLINF_IDLE_TIMEOUT", "600"))
"""A run nobody has looked at for this long stops itself (RLINF_IDLE_TIMEOUT, seconds)."""


def manager() -> RunManager:
    """The one RunManager of this server process, with the run store if it can be opened."""
    return _manager(_db_path())


@st.cache_resource
def _manager(db_path: str) -> RunManager:
    store, _ = _store(db_path)
    # Compiling the kernel takes seconds on a fresh checkout: do it beside the first page, not
    # before it, so the page is interactive at once (a Start meanwhile waits for the compile).
    warm = threading.Timer(WARM_UP_DELAY_S, warm_up)
    warm.daemon = True
    warm.start()
    return RunManager(max_active=MAX_ACTIVE, idle_timeout=IDLE_TIMEOUT_S, store=store)


def _db_path() -> str:
    """The cache key of the resources: one store (and manager) per database path."""
    return str(os.environ.get("RLINF_DB") or RunStore.default_path())


@st.cache_resource
def _store(db_path: str) -> tuple[RunStore | None, str | None]:
    try:
        store = RunStore(db_path)
        store.mark_interrupted()
        return store, None
    except (StoreError, OSError) as exc:
        return None, str(exc)


def store() -> RunStore | None:
    return _store(_db_path())[0]


def store_problem() -> str | None:
    """Why the run store could not be opened (runs then live only in memory)."""
    return _store(_db_path())[1]


def session_run_ids() -> list[str]:
    """This browser's runs, kept in two places: the URL (?run=...), so a reload (F5) finds
    them, and the session, because Streamlit drops query parameters on a page change."""
    ids = list(dict.fromkeys(st.query_params.get_all("run") + st.session_state.get("run_ids", [])))
    if ids != st.query_params.get_all("run"):
        st.query_params["run"] = ids
    return ids


def set_session_run_ids(run_ids: list[str]) -> None:
    ids = list(dict.fromkeys(run_ids))
    st.session_state["run_ids"] = ids
    st.query_params["run"] = ids
