"""One progress callback for every long training: ``on_progress(done, total)``; False stops.

Stable-Baselines3's ``_on_step() -> bool`` for tabular studies: the loop calls it after each
unit it finishes (a chunk of episodes, a configuration, a seed block, a Ray cell) with how many
of how many units are done, and stops when it answers False. A training stops there and keeps
the run so far (``training.train``); a study raises Cancelled, since part of a study is no
result. A callback that only shows the count may return None: it never stops anything.

Stopping *inside* a unit is the kernel's cancel flag (rlinf.core.cancel): a callback runs only
between units, so a page that must stop within a second sets the flag instead.
"""

from __future__ import annotations

from typing import Protocol

from rlinf.core.cancel import Cancelled


class Progress(Protocol):
    def __call__(self, done: int, total: int) -> bool | None:
        """``done`` of ``total`` units are finished; False: stop here."""


def go_on(on_progress: Progress | None, done: int, total: int) -> bool:
    """Tell ``on_progress`` (if any) the count; whether the loop goes on."""
    return on_progress is None or on_progress(done, total) is not False


def advance(on_progress: Progress | None, done: int, total: int) -> None:
    """Tell ``on_progress`` (if any) the count; Cancelled if it says stop (a study's loop)."""
    if not go_on(on_progress, done, total):
        raise Cancelled("stopped by its progress callback")
