"""Where this server's run store is: RLINF_DB, else the store's default path (one place, so the
process-wide resources and the identity secret beside the store agree)."""

from __future__ import annotations

import os

from rlinf.store.runstore import RunStore


def db_path() -> str:
    """The cache key of the process-wide resources: one store (and manager) per database path."""
    return str(os.environ.get("RLINF_DB") or RunStore.default_path())
