"""``rlinf runs stop``'s work: which stored runs a live dashboard trains, the requests
(rlinf.store.stops), and a bounded wait for the dashboard to honour them."""

from __future__ import annotations

import time
from collections.abc import Sequence

from rlinf.core.errors import BadValue, NotFound
from rlinf.core.ids import check_run_id
from rlinf.store import stops
from rlinf.store.runstore import RunStore, owner_alive

LIVE = ("running", "paused")
POLL_S = 0.1


def stop_runs(store: RunStore, run_ids: Sequence[str] | None, wait_s: float) -> tuple[list[str], list[str]]:
    """Ask for ``run_ids`` (None: every run a live dashboard trains) to stop and wait up to
    ``wait_s`` seconds; (stopped, not stopped yet). BadValue or NotFound (one line) for an id that is not
    a run training in a live process, and then nothing is asked."""
    if run_ids is None:
        targets = [r.run_id for r in store.list_runs() if r.status in LIVE and owner_alive(r.owner)]
    else:
        targets = list(dict.fromkeys(check_run_id(i) for i in run_ids))
        for run_id in targets:
            try:
                record = store.get_run(run_id)
            except KeyError:
                raise NotFound(f"no run {run_id!r} in {store.path}") from None
            if record.status not in LIVE or not owner_alive(record.owner):
                raise BadValue(f"run {run_id!r} is {record.status}, not training in a live dashboard: nothing to stop")
    if not targets:
        return [], []
    stops.request(store, targets)
    deadline = time.monotonic() + wait_s
    while True:
        left = [i for i in targets if store.get_run(i).status in LIVE]
        if not left or time.monotonic() >= deadline:
            break
        time.sleep(POLL_S)
    if left and wait_s > 0:
        stops.done(store, left)  # nobody honoured them in time: no stale request may stop a later run
    return [i for i in targets if i not in left], left
