"""One section of a page failing shows one line and leaves the rest of the page working."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

import streamlit as st

_log = logging.getLogger("rlinf.page")


@contextmanager
def section(name: str) -> Iterator[None]:
    """Run a page section; an unexpected exception becomes one ``st.error`` line naming it.

    The user sees the exception's type only (its message may hold server paths or data); the
    server's log gets the message and traceback. Streamlit's own control flow (rerun, stop)
    derives from BaseException and passes through.
    """
    try:
        yield
    except Exception as exc:  # the section is lost, the page and the user's runs are not
        _log.exception("%s failed", name)  # the whole traceback for the server's operator
        st.error(f"{name} could not be shown: {type(exc).__name__} (the server's log has the details)")
