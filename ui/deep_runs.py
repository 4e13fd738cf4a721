"""The deep multi-goal page's background training, one per browser: started holding one of the
run manager's training slots (counted against the server's, the session's and the address's caps
like every run and page job), found again by the browser's identity after a reload or on another
tab, and stopped by Stop, by the server's shutdown, or once no page has asked for
its snapshot for a few seconds (its tab closed: the page's one-second refresh stopped).

Only this browser's entry is ever looked up, so only its owner can stop it or change its β."""

from __future__ import annotations

import threading
import uuid

import streamlit as st

from rlinf.core.errors import UserError
from rlinf.deep.pair_run import PairRun, PairSettings
from ui import identity, state

WHAT = "deep multi-goal training (SAC vs TD3)"
_SESSION_OWNER = "_deep_owner"


class Registry:
    """owner -> the PairRun it started last (live or ended, so its last picture stays shown)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._runs: dict[str, PairRun] = {}

    def get(self, owner: str) -> PairRun | None:
        with self._lock:
            return self._runs.get(owner)

    def put(self, owner: str, run: PairRun) -> PairRun | None:
        """Make ``run`` the owner's; returns the one it replaces."""
        with self._lock:
            old, self._runs[owner] = self._runs.get(owner), run
            return old


@st.cache_resource
def registry() -> Registry:
    return Registry()


def owner() -> str:
    """This browser's identity (ui.identity), or this session's own key when it has none (headless)."""
    browser = identity.browser_id()
    if browser is not None:
        return browser
    return st.session_state.setdefault(_SESSION_OWNER, "session-" + uuid.uuid4().hex)


def current() -> PairRun | None:
    """This browser's run, its slot (while it trains) counted in this session's share."""
    run = registry().get(owner())
    if run is not None and run.alive:
        state.hold_slot_token(run.slot_token)
    return run


class StillTraining(UserError):
    """Start while this browser's run trains: one at a time per browser."""


def start(settings: PairSettings) -> PairRun:
    """A new run for this browser in a fresh slot: CapacityError (show it with st.error) when the
    server's, the session's or the address's cap binds, ConfigError for settings out of range,
    StillTraining while its previous run trains (Stop it first)."""
    settings.validate()
    previous = registry().get(owner())
    if previous is not None and previous.alive:
        raise StillTraining("this browser's deep run is still training: press Stop first")
    held = state.manager().take_slot(WHAT, session=state.session_tokens(), address=state.client_address())
    run = PairRun(settings, held)
    state.hold_slot_token(held.token)
    registry().put(owner(), run)
    return run.start()
