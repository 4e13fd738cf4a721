"""Process-wide resources (run manager, run store) and the session's runs and capabilities.

A browser owns the runs it started or continued: each live run records its browser's identity
(ui.identity, an HttpOnly cookie) and the store keeps the claim (rlinf.store.browsers), so a
reload (F5), another page or another tab of that browser still lists and controls them. A
session also holds the capability (the run's ``token``) of each run it started, which is all a
session without an identity (headless) owns. A link ``?run=<id>`` shows a run read-only to
anyone; no URL carries a capability.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import streamlit as st

from rlinf.core import settings
from rlinf.core.config import TrainConfig
from rlinf.core.ids import is_run_id
from rlinf.live import LiveRun, NotOwnerError, RunManager, Slot
from rlinf.store import browsers, identities
from rlinf.store.runstore import RunStore, StoreError
from ui import identity, origin
from ui.paths import db_path

MAX_ACTIVE = settings.later(settings.whole, "RLINF_MAX_RUNS", 8)
"""Server-wide cap on runs training at once (RLINF_MAX_RUNS)."""
MAX_PER_SESSION = settings.later(settings.whole, "RLINF_MAX_RUNS_PER_SESSION", max(1, MAX_ACTIVE // 2))
"""One session's share of MAX_ACTIVE, runs and in-line jobs (β sweeps, fine-tuning) together
(RLINF_MAX_RUNS_PER_SESSION; default half the server cap)."""
MAX_PER_ADDRESS = settings.later(settings.whole, "RLINF_MAX_RUNS_PER_ADDRESS", MAX_PER_SESSION)
"""One client address's share of MAX_ACTIVE, whatever browser identities it shows
(RLINF_MAX_RUNS_PER_ADDRESS; default one browser's share): a cookie costs nothing to mint, an
address does. Behind a proxy, set RLINF_TRUSTED_PROXY so that its X-Forwarded-For counts."""
MAX_SESSION_RUNS = 50
"""Most runs a session lists (and its URL carries): Streamlit drops a query string with more
than about a thousand parameters, and with it every run."""
IDLE_TIMEOUT_S = settings.later(settings.number, "RLINF_IDLE_TIMEOUT", 600.0, above=True)
"""A run nobody has looked at for this long stops itself (RLINF_IDLE_TIMEOUT, seconds)."""


def manager() -> RunManager:
    """The one RunManager of this server process, with the run store if it can be opened."""
    return _manager(db_path())


@st.cache_resource
def _manager(db_path: str) -> RunManager:
    store, _ = _store(db_path)  # the kernel is compiled as the server starts (ui/server.py)
    return RunManager(
        max_active=MAX_ACTIVE,
        idle_timeout=IDLE_TIMEOUT_S,
        store=store,
        max_per_session=MAX_PER_SESSION,
        max_per_address=MAX_PER_ADDRESS,
    )


@st.cache_resource
def _store(db_path: str) -> tuple[RunStore | None, str | None]:
    try:
        store = RunStore(db_path)
        store.mark_interrupted()
        if not store.read_only:
            identities.migrate(store, identity.secret())  # raw cookies of older versions, once
        return store, None
    except (StoreError, OSError) as exc:
        return None, str(exc)


def store() -> RunStore | None:
    return _store(db_path())[0]


def store_problem() -> str | None:
    """Why the run store could not be opened (runs then live only in memory)."""
    return _store(db_path())[1]


def session_run_ids() -> list[str]:
    """The runs this page lists: the browser's own (started or continued by it: live here, or
    stored with its claim, e.g. after a restart) and the runs it views (``?run=ID`` links, read
    only), oldest first, at most MAX_SESSION_RUNS. The URL's ``?run=`` mirrors the list: ids
    only, never a capability (ownership travels in the browser's cookie, ui.identity)."""
    viewed = st.session_state.get("run_ids", [])
    new = [i for i in dict.fromkeys(st.query_params.get_all("run")) if i not in viewed and _known(i)]
    ids = list(dict.fromkeys(_own_ids() + viewed + new))[-MAX_SESSION_RUNS:]
    st.session_state["run_ids"] = ids
    _sync_url(ids)
    return ids


def set_session_run_ids(run_ids: list[str]) -> None:
    """Make ``run_ids`` the runs this session views besides its browser's own."""
    ids = [i for i in dict.fromkeys(run_ids) if is_run_id(i)][-MAX_SESSION_RUNS:]
    st.session_state["run_ids"] = ids
    _sync_url(list(dict.fromkeys(_own_ids() + ids))[-MAX_SESSION_RUNS:])


def owns(run_id: str) -> bool:
    """Whether ``run_id`` is this browser's run (live or stored): its to stop, continue, remove."""
    return run_id in _own_ids()


def controls(run_id: str) -> bool:
    """Whether this session may pause, resume, stop, tweak, edit or remove the live run ``run_id``
    (its browser started or continued it); others' runs are read-only: view, overlay, export."""
    return control(run_id) is not None


def control(run_id: str) -> LiveRun | None:
    """The live run ``run_id`` to control, if it is this browser's (or this session's); else None."""
    token = _keys().get(run_id)
    if token is None:
        return None
    try:
        return manager().control(run_id, token)
    except (KeyError, NotOwnerError):
        return None


def start(config: TrainConfig, *, label: str = "", throttle: float | None = None, preset: str | None = None) -> LiveRun:
    """Start a run owned by this browser and list it (``preset``: the study preset it is part
    of); CapacityError when the server or this browser's share (MAX_PER_SESSION) is full,
    ConfigError/ValueError for bad input."""
    live = manager().start(
        config,
        label=label,
        throttle=throttle,
        session=_session_tokens(),
        owner=identity.browser_id(),
        address=client_address(),
        preset=preset,
    )
    _own(live)
    return live


def continue_run(run_id: str, throttle: float | None = None) -> LiveRun:
    """Continue a stored run (interrupted, stopped or error) as this browser's own, at
    ``throttle`` episodes/s (None: full speed; a run's speed is not stored with it)."""
    live = manager().continue_run(
        run_id, session=_session_tokens(), throttle=throttle, owner=identity.browser_id(), address=client_address()
    )
    _own(live)
    return live


def remove(run_id: str) -> None:
    """Take ``run_id`` off this browser's page; a run it owns is also stopped, forgotten by the
    server and no longer claimed (its stored record stays, in the Run library)."""
    if (token := _keys().get(run_id)) is not None:
        with contextlib.suppress(NotOwnerError):
            manager().remove(run_id, token)
    st.session_state.get("run_keys", {}).pop(run_id, None)
    if (stored := store()) is not None and owns(run_id):
        with contextlib.suppress(StoreError):
            browsers.forget(stored, [run_id])
    set_session_run_ids([i for i in st.session_state.get("run_ids", []) if i != run_id])


def next_free() -> str:
    """When a slot frees by itself, in words, for this session (rlinf.live.RunManager.next_free)."""
    return manager().next_free(_session_tokens())


def free_slots() -> int:
    """How many more runs or jobs this session may start now (its share, its address's and the
    server's cap)."""
    return manager().free_slots(_session_tokens(), client_address())


def free_and_why() -> tuple[int, str]:
    """free_slots() and the cap that bounds it, in words (rlinf.live.RunManager.free_and_why)."""
    return manager().free_and_why(_session_tokens(), client_address())


def client_address() -> str | None:
    """The client's address as ui.origin decided it (a trusted proxy's X-Forwarded-For, else the
    peer; loopback as 127.0.0.1); None outside a server (headless AppTest)."""
    return st.context.headers.get(origin.CLIENT)


@contextlib.contextmanager
def slot(what: str) -> Iterator[Slot]:
    """Hold one of this session's training slots while a page trains in its own script run (a β
    sweep, a fine-tuning): CapacityError (show it with st.error) if none is free. The slot is
    released when the block ends, however it ends, including when Streamlit stops the script
    because its tab went away (at the next st.* call, e.g. a progress update). A job run with
    ``ui.jobs.run`` is cancelled once the slot is revoked (the server shuts down)."""
    held = manager().take_slot(what, session=_session_tokens(), address=client_address())
    slots = st.session_state.setdefault("slot_keys", [])
    slots.append(held.token)
    try:
        yield held
    finally:
        held.release()
        with contextlib.suppress(ValueError):
            slots.remove(held.token)


def _own(live: LiveRun) -> None:
    st.session_state.setdefault("run_keys", {})[live.run_id] = live.token
    set_session_run_ids(st.session_state.get("run_ids", []) + [live.run_id])


def _own_ids() -> list[str]:
    """This browser's runs: live here, or stored with its claim; and the runs this session
    started (a session without a browser identity, e.g. headless, owns those only)."""
    ids = list(st.session_state.get("run_keys", {}))
    if (browser := identity.browser_id()) is not None:
        if (stored := store()) is not None:
            with contextlib.suppress(StoreError):
                ids += browsers.runs_of(stored, browser)
        ids += [live.run_id for live in manager().owned_by(browser)]
    return list(dict.fromkeys(ids))


def _keys() -> dict[str, str]:
    """run id -> capability of the live runs this session may control: its browser's and its own."""
    keys = dict(st.session_state.get("run_keys", {}))
    if (browser := identity.browser_id()) is not None:
        keys.update({live.run_id: live.token for live in manager().owned_by(browser)})
    return keys


def session_tokens() -> list[str]:
    """Every capability this session holds (what the manager counts towards its share)."""
    return _session_tokens()


def hold_slot_token(token: str) -> None:
    """Count a slot this browser holds beyond one script run (the deep page's background
    training) in this session's share, e.g. after a reload found it."""
    slots = st.session_state.setdefault("slot_keys", [])
    if token not in slots:
        slots.append(token)


def _session_tokens() -> list[str]:
    """Every capability this session holds: its runs' and its in-line jobs' slots."""
    return list(_keys().values()) + list(st.session_state.get("slot_keys", []))


def _sync_url(ids: list[str]) -> None:
    """Put the listed ids (never a capability) in the URL; drop any ``key`` an old link carries."""
    if st.query_params.get_all("run") != ids:
        st.query_params["run"] = ids
    if "key" in st.query_params:
        del st.query_params["key"]


def _known(run_id: str) -> bool:
    """A valid id of a run live in this server or kept in its store."""
    if not is_run_id(run_id):
        return False
    if manager().get(run_id) is not None:
        return True
    stored = store()
    if stored is None:
        return False
    try:
        stored.get_run(run_id)
    except (KeyError, StoreError):
        return False
    return True
