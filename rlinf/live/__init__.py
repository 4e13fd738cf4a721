"""Runs trained in background threads, for the dashboard: start, pause, stop, tweak, edit.

A :class:`RunManager` (one per process; the app keeps it in ``st.cache_resource``) owns the
runs. Each :class:`LiveRun` trains in its own thread, chunk by chunk. Stop, pause, parameter
changes and world edits cancel the chunk in flight (the kernel notices within about a thousand
steps; a cancelled chunk leaves no trace, so results never depend on it) and apply at once.
Readers never wait for the kernel: after each chunk the worker publishes under a lock, and
:meth:`LiveRun.snapshot` returns views of the filled part of the history (columns below ``n``
are never written again) plus copies of Q.

Nothing runs for ever unseen: the manager caps concurrent runs (running and paused runs hold a
thread, so both count; a run asked to stop frees its slot at once), and a run nobody has
snapshotted for ``idle_timeout`` seconds, paused or not, stops itself, keeping what it learned.

A failing run store never stops training: the run says it is unsaved, and the next chunk that
can be saved writes everything missed, so the store never has holes.

Ownership: every run has an unguessable capability, :attr:`LiveRun.token`, that only the caller
of :meth:`RunManager.start` / :meth:`RunManager.continue_run` receives; control through the
manager (:meth:`RunManager.control`, :meth:`RunManager.remove`) needs it, and a session's share
of the cap (``max_per_session``) is counted by the tokens it presents. Long jobs that train
in-line (β sweeps, fine-tuning) hold a :class:`Slot` so they count against both caps too.

Shutdown: when the process ends (Ctrl-C or SIGTERM of the server), every run stops at a chunk
boundary, is saved and is marked ``interrupted``, so it can be continued after a restart.
"""

from rlinf.live.manager import RunManager, shutdown_all
from rlinf.live.run import LiveRun
from rlinf.live.timing import ACTIVE
from rlinf.live.views import CapacityError, NotOwnerError, Slot, Snapshot, TweakResult

__all__ = [
    "ACTIVE",
    "CapacityError",
    "LiveRun",
    "NotOwnerError",
    "RunManager",
    "Slot",
    "Snapshot",
    "TweakResult",
    "shutdown_all",
]
