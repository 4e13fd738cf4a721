"""An in-page job (a β sweep) that ends within a second of its session ending.

Streamlit asks a session's script to stop when its tab goes away (or reruns it when a widget
changes), and the script notices at its next ``st.*`` call. A job trained in the script thread
makes no such call inside a training, so it would run on for minutes. Here the work runs on a
worker thread with a kernel cancel flag, while the script thread makes an ``st.*`` call (the
progress bar) every POLL_S seconds: whatever ends the script, or the server revoking the slot,
sets the flag, and the kernel drops its chunk within about a thousand steps.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from rlinf.live import Slot

POLL_S = 0.2
"""How often the script thread looks at Streamlit (and the slot) while the work trains."""

T = TypeVar("T")


def run(work: Callable[[np.ndarray], T], held: Slot, show: Callable[[], None]) -> T:
    """``work(cancel)`` on a worker thread; ``show()`` (an ``st.*`` call, e.g. a progress update)
    every POLL_S seconds on this one. Returns the work's result or re-raises its error; if this
    thread is stopped (StopException, RerunException) or the slot is revoked, the flag is set
    and the worker joined before this returns or raises."""
    cancel = np.zeros(1, dtype=np.uint8)
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            outcome["result"] = work(cancel)
        except BaseException as exc:  # handed to the script thread
            outcome["error"] = exc

    worker = threading.Thread(target=target, name="rlinf-page-job", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(POLL_S)
            if held.revoked:
                cancel[0] = 1
            show()  # Streamlit raises here once the session has ended or reruns
    finally:
        cancel[0] = 1
        worker.join()
    if "error" in outcome:
        raise outcome["error"]  # type: ignore[misc]
    return outcome["result"]  # type: ignore[return-value]


class Tally:
    """A job's ``on_progress(done, total)`` (rlinf.core.progress): the worker thread counts, the
    script thread's ``show()`` reads ``count``, one attribute, so always a pair that was sent.
    It never stops the job: the cancel flag does, within a chunk."""

    def __init__(self, total: int = 1) -> None:
        self.count = (0, total)

    def __call__(self, done: int, total: int) -> bool:
        self.count = (done, total)
        return True

    @property
    def fraction(self) -> float:
        done, total = self.count
        return min(done / total, 1.0) if total > 0 else 0.0
