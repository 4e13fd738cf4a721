"""One section of a page failing shows one line and leaves the rest of the page working."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import streamlit as st


@contextmanager
def section(name: str) -> Iterator[None]:
    """Run a page section; an unexpected exception becomes one ``st.error`` line naming it.

    Streamlit's own control flow (rerun, stop) derives from BaseException and passes through.
    """
    try:
        yield
    except Exception as exc:  # the section is lost, the page and the user's runs are not
        message = str(exc).strip().splitlines()[0][:300] if str(exc).strip() else ""
        st.error(f"{name} could not be shown: {type(exc).__name__}{': ' + message if message else ''}")
