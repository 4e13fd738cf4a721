"""Who is this browser? The owner of the demonstrations it records.

Placeholder until the per-browser HttpOnly cookie lands (the "trainpage" work replaces this
module with the same function): a random id kept in ``st.session_state``, so it lasts for one
session (a reload starts a new one, and with it a new owner).
"""

from __future__ import annotations

import secrets

import streamlit as st

_KEY = "rlinf-browser-id"


def browser_id() -> str | None:
    """This browser's id (None when it has none yet)."""
    if _KEY not in st.session_state:
        st.session_state[_KEY] = secrets.token_urlsafe(16)
    return st.session_state[_KEY]
