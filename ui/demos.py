"""The process-wide demonstration store (in the run store's file) for the Play page."""

from __future__ import annotations

import streamlit as st

from rlinf.store.class_shares import ClassShares
from rlinf.store.demos import DemoStore
from rlinf.store.identities import keyed
from rlinf.store.runstore import RunStore, StoreError
from ui import identity, state


@st.cache_resource
def _demo_store(path: str, _runs: RunStore) -> tuple[DemoStore | None, str | None]:
    try:
        return DemoStore(_runs), None
    except StoreError as exc:
        return None, str(exc)


def store() -> tuple[DemoStore | None, str | None]:
    """The demonstration store, or None and why it cannot be opened."""
    runs = state.store()
    if runs is None:
        return None, state.store_problem()
    return _demo_store(str(runs.path), runs)


def keyed_address() -> str | None:
    """This client's address as the demonstration ceilings count it: the keyed form
    (rlinf.store.identities), so the store file does not list classmates' addresses."""
    address = state.client_address()
    return None if address is None else keyed(identity.secret(), address)


@st.cache_resource
def _class_shares(path: str, _runs: RunStore) -> ClassShares:
    return ClassShares(_runs)


def class_shares() -> ClassShares | None:
    """Which browsers share their demonstrations with the class (None: no store)."""
    runs = state.store()
    return None if runs is None else _class_shares(str(runs.path), runs)
