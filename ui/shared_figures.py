"""Figures shared by every session on this server, keyed by what they show.

A grid picture is a pure function of its run's progress (episodes done, world revision, β) and
of how it is drawn, and building and encoding one costs milliseconds of the server's one GIL.
Every viewer of a run, and every tick of a run that is paused or done, gets the same encoded
figure (an immutable JSON string from ``ui.live_figures.figure_json``); at most 64 are kept.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import TypeVar

T = TypeVar("T")
MAX_ENTRIES = 64
# Enough for the pictures a class of 30 has on screen (each session shows up to 4).

_lock = threading.Lock()
_figures: OrderedDict[Hashable, object] = OrderedDict()


def figure(key: Hashable, build: Callable[[], T]) -> T:
    """The figure cached under ``key``, built (outside the lock) when it is not there."""
    with _lock:
        if key in _figures:
            _figures.move_to_end(key)
            return _figures[key]
    made = build()
    with _lock:
        _figures[key] = made
        while len(_figures) > MAX_ENTRIES:
            _figures.popitem(last=False)
    return made
