"""Which browsers share their demonstrations with the class: an opt-in flag per browser.

Kept in its own table of the run store's file (not a column of ``demos``) so that sharing never
touches how sets are stored, owned or bounded: a browser opts in or out, and the Class view reads
the sets of the browsers that did. Nothing here names a browser to anyone: the view numbers the
players in the order they opted in.
"""

from __future__ import annotations

import sqlite3
import time

from rlinf.store.runstore import RunStore

_SCHEMA = "CREATE TABLE IF NOT EXISTS class_shares (owner TEXT PRIMARY KEY NOT NULL, since REAL NOT NULL)"


class ClassShares:
    """The opt-in flags, in the file of a :class:`RunStore` (its connections, locks and retries)."""

    def __init__(self, store: RunStore) -> None:
        self.store = store
        if not store.read_only:
            store.transaction(lambda conn: conn.execute(_SCHEMA), write=True)

    def set(self, owner: str, shared: bool) -> None:
        """Opt ``owner`` in (keeping its first opt-in time) or out."""

        def txn(conn: sqlite3.Connection) -> None:
            if shared:
                conn.execute("INSERT OR IGNORE INTO class_shares VALUES (?, ?)", (owner, time.time()))
            else:
                conn.execute("DELETE FROM class_shares WHERE owner = ?", (owner,))

        self.store.transaction(txn, write=True)

    def owners(self) -> list[str]:
        """Every browser that shares, in the order they opted in."""

        def txn(conn: sqlite3.Connection) -> list[str]:
            try:
                rows = conn.execute("SELECT owner FROM class_shares ORDER BY since, owner").fetchall()
            except sqlite3.OperationalError:  # a read-only store made before the table existed
                return []
            return [r[0] for r in rows]

        return self.store.transaction(txn)

    def shared(self, owner: str) -> bool:
        return owner in self.owners()
