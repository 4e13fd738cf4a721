"""How often the Train page's live parts refresh: none when nothing trains, brisk just after a
Start, and slower (never silent) when the server trains many runs for many viewers."""

from __future__ import annotations

import time

from rlinf.live import RunManager
from ui import state

BRISK_S = 5.0
# For this long after a Start the curves refresh twice a second, then once a second.
RUNS_PER_SECOND_OF_REFRESH = 20
MAX_STRETCH = 2.5
# With more than 20 runs training on the server, every viewer's refresh interval stretches in
# proportion, up to 2.5× (2.5 s for the live view): a class of 30 stays live on 2 cores.
STATUS_EVERY_S = 30.0
# The run table's rerun while runs train, besides the one a status change asks for: each
# Streamlit rerun costs the browser 25-60 ms of main thread (docs/load.md), the live lines and
# curves refresh without one (ui.live_feed).
PICTURES_EVERY_S = 15.0
# The grid pictures' refresh while runs train (each says the episode it shows), stretched with load.


def interval(active: bool, mgr: RunManager, started_at: float | None = None, base: float = 1.0) -> float | None:
    """The live feed's interval (asked at each of its answers, outside any script run): none when
    nothing trains, brisk in the seconds after a Start at ``started_at``, and longer when the
    server trains many runs for many viewers (slower, never silent)."""
    if not active:
        return None
    busy = len(mgr.active())
    brisk = started_at is not None and time.monotonic() - started_at < BRISK_S
    if busy <= RUNS_PER_SECOND_OF_REFRESH and brisk:
        return base / 2  # brisk only while the server is not busy
    return base * min(MAX_STRETCH, max(1.0, busy / RUNS_PER_SECOND_OF_REFRESH))


def refresh_every(active: bool, base: float = 1.0) -> float | None:
    """A polling interval of this page: none when nothing trains, and longer when the server
    trains many runs for many viewers (slower, never silent). Never brisk: a fragment keeps the
    interval of the full run that drew it, and the seconds after a Start are soon over."""
    return interval(active, state.manager(), base=base)
