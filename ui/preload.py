"""What the first page run and the first Start load on first use, loaded as the server starts
instead (a daemon thread, while the first browser is still fetching Streamlit's page), so the
first visitor's page runs do not pay for it.

Measured on Streamlit 1.68 (each page run's new ``sys.modules``, ``python -X importtime``): the
first page run imported ``streamlit.emojis`` (0.16 s: the menu's icons are checked against it)
and walked every loaded module's file once for ``inspect.stack()`` (0.14 s: Streamlit's first
element checks whether it runs in a REPL; inspect keeps what it found); the first Start imported
pyarrow (0.07 s: a component's arguments) and plotly's ``Figure`` (the pictures).
"""

from __future__ import annotations

import inspect
import threading


def preload() -> None:
    """Import and fill now what a page run would import and fill on first use."""
    import plotly.graph_objects as go
    import pyarrow  # noqa: F401
    import streamlit.emojis  # noqa: F401

    go.Figure  # noqa: B018  (plotly loads its classes on first attribute access)
    inspect.stack()


def preload_in_background() -> threading.Thread:
    thread = threading.Thread(target=preload, name="rlinf-preload", daemon=True)
    thread.start()
    return thread
