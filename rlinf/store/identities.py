"""Identities as the store keeps them: a keyed hash of a browser's cookie, never the cookie.

A cookie value is a bearer credential: whoever holds it controls that browser's runs. The run
store is a file other local users may read, so it keeps ``HMAC-SHA256(secret, cookie)`` in
``run_browsers.browser`` and ``demos.owner``, with the secret in a 0600 file beside the store
(created on first use). Reading the store tells nobody a cookie to present. Client addresses
(the per-address ceilings) are kept the same way.

Stores written before this kept raw cookie values: :func:`migrate` rewrites them once.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import sqlite3
from pathlib import Path

from rlinf.store.runstore import RunStore

PREFIX = "h1:"
"""Marks a keyed value (a raw cookie, 32 characters of [A-Za-z0-9_-], never starts with it)."""
_SECRET_BYTES = 32
_COLUMNS = (("run_browsers", "browser"), ("demos", "owner"))


def secret_path(db_path: str | Path) -> Path:
    """Where the secret of the store at ``db_path`` lives: beside it."""
    return Path(f"{db_path}.secret")


def load_secret(db_path: str | Path) -> bytes:
    """The store's secret, created (mode 0600, exclusively: two servers starting at once agree)
    on first use; OSError if it can be neither read nor made."""
    path = secret_path(db_path)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        data = path.read_bytes()
        if len(data) < _SECRET_BYTES:  # a creator is still writing, or the file was cut short
            raise OSError(f"{path} holds {len(data)} bytes, not a secret of {_SECRET_BYTES}: remove it") from None
        return data
    with os.fdopen(fd, "wb") as out:
        out.write(secrets.token_bytes(_SECRET_BYTES))
    return path.read_bytes()


def keyed(secret: bytes, value: str) -> str:
    """The stored form of an identity (or address) ``value``."""
    return PREFIX + hmac.new(secret, value.encode(), hashlib.sha256).hexdigest()


def migrate(store: RunStore, secret: bytes) -> int:
    """Replace raw cookie values kept by older versions with their keyed form; how many rows."""

    def txn(conn: sqlite3.Connection) -> int:
        changed = 0
        for table, column in _COLUMNS:
            if conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (table,)).fetchone():
                raw = conn.execute(
                    f"SELECT DISTINCT {column} FROM {table} WHERE {column} IS NOT NULL AND {column} NOT LIKE ?",
                    (PREFIX + "%",),
                ).fetchall()
                if raw:  # the raw values must not linger in the file's free pages
                    conn.execute("PRAGMA secure_delete = ON")
                for (value,) in raw:
                    cur = conn.execute(
                        f"UPDATE {table} SET {column} = ? WHERE {column} = ?", (keyed(secret, value), value)
                    )
                    changed += cur.rowcount
        return changed

    return store.transaction(txn, write=True)
