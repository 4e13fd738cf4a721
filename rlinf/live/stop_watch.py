"""The dashboard's side of ``rlinf runs stop``: a thread that looks at the run store's stop
requests (rlinf.store.stops) every POLL_S seconds while the manager has runs training, and
stops the ones this process trains. It ends by itself once nothing trains (the next start
starts it again), so an idle server, and every test's manager, polls nothing."""

from __future__ import annotations

import threading
import weakref
from typing import Any, Protocol

from rlinf.live.timing import ACTIVE
from rlinf.store import stops


class RunManager(Protocol):
    """What the watcher needs of rlinf.live.RunManager (declared here: the manager imports this)."""

    store: Any

    def keep_watching(self) -> bool: ...
    def get(self, run_id: str) -> Any: ...


POLL_S = 0.25
"""How often the store is asked: a request is honoured within a second, with room to spare."""
OPERATOR_WARNING = "stopped by the server's operator (rlinf runs stop); what it learned is kept"


def watch(manager: RunManager) -> threading.Thread:
    """Start the watcher of ``manager`` (which must have a store); returns its thread."""
    ref = weakref.ref(manager)
    thread = threading.Thread(target=_loop, args=(ref, manager.store), name="rlinf-stop-watch", daemon=True)
    thread.start()
    return thread


def _loop(ref: weakref.ref, store) -> None:
    stop = threading.Event()
    while not stop.wait(POLL_S):
        manager = ref()
        if manager is None or not manager.keep_watching():
            return
        try:
            honour(manager, store)
        except Exception:  # a store that fails now may work at the next poll; training goes on
            pass
        del manager


def honour(manager: RunManager, store) -> list[str]:
    """Stop the runs asked to stop that ``manager`` trains; their ids (their requests dropped)."""
    if not stops.has_requests(store):
        return []
    stopped = []
    for run_id in stops.pending(store):
        live = manager.get(run_id)
        if live is not None and live.status in ACTIVE:
            live.stop(warning=OPERATOR_WARNING)
            stopped.append(run_id)
    if stopped:
        stops.done(store, stopped)
    return stopped
