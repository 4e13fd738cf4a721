"""Settings that survive page changes.

Streamlit forgets a widget's value when a page that does not draw it runs. A widget whose key
goes through :func:`keep` gets its default once, from session state (never a ``value=``
argument, so the two never disagree), and :func:`restore`, run first on every page by
``ui.menu.page``, hands the kept values back to session state before the page draws.
"""

from __future__ import annotations

from typing import Any

import streamlit as st

_KEPT = "_kept_keys"


def keep(key: str, default: Any) -> str:
    """Give widget ``key`` its ``default`` unless the session has a value; return the key."""
    st.session_state.setdefault(_KEPT, set()).add(key)
    st.session_state.setdefault(key, default)
    return key


def restore() -> None:
    """Re-assign every kept value, so a page that does not draw its widget keeps it too."""
    for key in st.session_state.get(_KEPT, ()):
        if key in st.session_state:
            st.session_state[key] = st.session_state[key]
