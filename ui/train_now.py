"""A page's study trained now: one of the session's training slots, a progress bar, and the work
beside the script (ui.jobs), so it stops within a second once the tab is gone, the user leaves
the page or edits a field, or the server shuts down."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np
import streamlit as st

from rlinf.core.cancel import Cancelled
from rlinf.core.progress import Progress
from rlinf.live import CapacityError
from ui import jobs, state

T = TypeVar("T")


def train_now(
    what: str,
    work: Callable[[np.ndarray, Progress], T],
    says: Callable[[int, int], str],
    total: int = 1,
    running: tuple[str, object] | None = None,
) -> T:
    """``work(cancel, on_progress)`` holding a slot named ``what`` (CapacityError if none is free),
    under a bar that says ``says(done, total)`` (``total``: the units expected, until the work
    counts them). ``running`` (key, value) is kept in the session
    state while it trains and left there if the script is stopped (the next visit can say the work
    was cancelled); an error or the end removes it. The server revoking the slot (it shuts down)
    is CapacityError."""
    tally = jobs.Tally(total)
    with state.slot(what) as held:
        bar = st.progress(0.0, text=says(*tally.count))

        def show() -> None:
            bar.progress(tally.fraction, text=says(*tally.count))

        if running is not None:
            st.session_state[running[0]] = running[1]
        try:
            result = jobs.run(lambda cancel: work(cancel, tally), held, show)
        except Cancelled:
            raise CapacityError(f"the server is shutting down: the {what} was stopped") from None
        except Exception:
            _forget(running)  # it failed: not cancelled
            raise
        _forget(running)
    bar.empty()
    return result


def _forget(running: tuple[str, object] | None) -> None:
    if running is not None:
        st.session_state.pop(running[0], None)
