"""Which browser a stored run belongs to: the dashboard's runs follow the browser that started
or continued them (its random identity, kept in a cookie by ui.identity), across reloads,
pages, tabs and server restarts, while no URL carries a capability.

One small table beside the run store's own (created on first use; a file without it has no
claims). A claim is dropped when its browser removes the run from its page; rows of deleted runs
are ignored (a run id used again is claimed afresh).
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Sequence

from rlinf.store.runstore import RunStore

MAX_LISTED = 50
"""Most runs one browser's list returns (its newest): the Train page lists at most this many."""
_TABLE = """CREATE TABLE IF NOT EXISTS run_browsers (
    run_id TEXT PRIMARY KEY NOT NULL,
    browser TEXT NOT NULL,
    claimed REAL NOT NULL)"""


def _exists(conn: sqlite3.Connection) -> bool:
    return conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'run_browsers'").fetchone() is not None


def claim(store: RunStore, run_id: str, browser: str) -> None:
    """Make ``run_id`` the run of ``browser`` (the one that started or continued it last)."""

    def txn(conn: sqlite3.Connection) -> None:
        conn.execute(_TABLE)
        conn.execute("INSERT OR REPLACE INTO run_browsers VALUES (?, ?, ?)", (run_id, browser, time.time()))

    store._run(txn, write=True)


def forget(store: RunStore, run_ids: Sequence[str]) -> None:
    """Drop the claims on ``run_ids`` (their browser removed them from its page)."""

    def txn(conn: sqlite3.Connection) -> None:
        if _exists(conn):
            conn.executemany("DELETE FROM run_browsers WHERE run_id = ?", [(i,) for i in run_ids])

    store._run(txn, write=True)


def runs_of(store: RunStore, browser: str) -> list[str]:
    """The stored runs ``browser`` has claimed, oldest claim first (at most MAX_LISTED, the newest)."""

    def txn(conn: sqlite3.Connection) -> list[str]:
        if not _exists(conn):
            return []
        rows = conn.execute(
            "SELECT b.run_id FROM run_browsers b JOIN runs r ON r.run_id = b.run_id "
            "WHERE b.browser = ? ORDER BY b.claimed DESC LIMIT ?",
            (browser, MAX_LISTED),
        ).fetchall()
        return [r[0] for r in reversed(rows)]

    return store._run(txn)


def browser_of(store: RunStore, run_id: str) -> str | None:
    """The browser that claims ``run_id``, if any."""

    def txn(conn: sqlite3.Connection) -> str | None:
        if not _exists(conn):
            return None
        row = conn.execute("SELECT browser FROM run_browsers WHERE run_id = ?", (run_id,)).fetchone()
        return row[0] if row else None

    return store._run(txn)
