"""Stop requests through the run store: the operator's ``rlinf runs stop`` writes one, the
dashboard that trains the run honours it (rlinf.live.RunManager watches for them).

A shell on the server is the operator's control over every browser's runs: no browser can stop
another's run, and before this the only way to stop a runaway 1,000,000-episode run was to
restart the server. One small table beside the run store's own (created on first use); a
request is dropped once honoured, or after REQUEST_TTL_S if no live dashboard holds the run.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Sequence

from rlinf.store.runstore import RunStore

REQUEST_TTL_S = 60.0
"""A request nobody honoured within this long is forgotten (the run was not live anywhere)."""
MAX_REQUESTS = 10_000
"""Most requests one call writes: the store's runs are bounded; this bounds the table too."""
_TABLE = "CREATE TABLE IF NOT EXISTS stop_requests (run_id TEXT PRIMARY KEY NOT NULL, asked REAL NOT NULL)"


def _exists(conn: sqlite3.Connection) -> bool:
    return conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'stop_requests'").fetchone() is not None


def request(store: RunStore, run_ids: Sequence[str]) -> None:
    """Ask whichever dashboard trains ``run_ids`` to stop them."""

    def txn(conn: sqlite3.Connection) -> None:
        conn.execute(_TABLE)
        now = time.time()
        rows = [(i, now) for i in run_ids[:MAX_REQUESTS]]
        conn.executemany("INSERT OR REPLACE INTO stop_requests VALUES (?, ?)", rows)

    store.transaction(txn, write=True)


def pending(store: RunStore) -> list[str]:
    """The runs asked to stop and not yet stopped (requests older than REQUEST_TTL_S dropped)."""

    def txn(conn: sqlite3.Connection) -> list[str]:
        if not _exists(conn):
            return []
        conn.execute("DELETE FROM stop_requests WHERE asked < ?", (time.time() - REQUEST_TTL_S,))
        return [r[0] for r in conn.execute("SELECT run_id FROM stop_requests ORDER BY asked LIMIT ?", (MAX_REQUESTS,))]

    return store.transaction(txn, write=True)


def done(store: RunStore, run_ids: Sequence[str]) -> None:
    """Drop the requests of runs that were stopped."""

    def txn(conn: sqlite3.Connection) -> None:
        if _exists(conn):
            conn.executemany("DELETE FROM stop_requests WHERE run_id = ?", [(i,) for i in run_ids])

    store.transaction(txn, write=True)


def has_requests(store: RunStore) -> bool:
    """Whether any request waits (a read, no write: what the dashboard's watcher asks twice a second)."""

    def txn(conn: sqlite3.Connection) -> bool:
        return _exists(conn) and conn.execute("SELECT 1 FROM stop_requests LIMIT 1").fetchone() is not None

    return store.transaction(txn)
