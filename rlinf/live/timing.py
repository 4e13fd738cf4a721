"""How often live runs train, publish and time out: the numbers the run manager is tuned by."""

from __future__ import annotations

from rlinf.core.config import TWEAK_FIELDS

ACTIVE = ("running", "paused")
"""Statuses that hold a worker thread."""
THROTTLE_CHUNK_SECONDS = 0.5
"""A throttled run trains this many seconds' worth of episodes per chunk: fine enough for a
curve redrawn every second, coarse enough that 60 throttled runs do not spend the GIL on
hundreds of tiny chunks a second."""
FIRST_SECOND_CHUNK_SECONDS = 0.1
"""For its first second a throttled run trains a tenth of a second's worth per chunk: the curve a
Start draws then moves at the page's first refresh, not up to half a second later."""
BUSY_RUNS = 30
"""With more runs than this training on the server, throttled chunks grow in proportion (up to
twice as long): the page then refreshes every 1.5-2.5 s anyway, and each chunk is a store
transaction and some Python under the one GIL that every viewer's refresh needs."""
CHUNK_SECONDS = 0.04
"""Target kernel time per chunk: progress is published about this often."""
ONE_CORE_BELOW_S = 0.02
"""A chunk expected to take less time than this trains on the run's own thread: handing its
seeds to the core pool costs more (thread hand-offs under the GIL, with a class's 60 runs
training) than the second core saves."""
STORE_RETRY_SECONDS = 5.0
"""After a failed store write, wait this long before trying again (catching up is not free)."""
TWEAKABLE = tuple(TWEAK_FIELDS)
IDLE_WARNING = "stopped: nobody looked at this run for a while (what it learned is kept)"
RELEASED_WARNING = (
    "stopped: nobody looked at this run (its tab was closed?) and another session needed its slot "
    "(what it learned is kept)"
)
RELEASE_AFTER_S = 120.0
"""A run nobody has looked at for this long (an open tab looks every second, a hidden one at
least once a minute) gives its slot to another session that asks for one, long before the idle
timeout stops it anyway."""
WATCHED_S = 5.0
"""A run looked at within this many seconds has an open tab: no timeout will free its slot."""
UNSAVED = "not saved to the run store: "
"""How the warning of a run whose store writes fail begins (cleared once a write catches up)."""


SHUTDOWN_TIMEOUT_S = 10.0
"""How long the process waits at exit for runs to save their last chunk."""
