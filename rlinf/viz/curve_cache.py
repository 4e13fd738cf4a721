"""Learning-curve summaries kept across dashboard refreshes and extended by the new episodes only.

A refresh that smoothed every seed's whole history and took the band over every column cost
O(seeds × episodes) per curve; smoothing carries a per-seed state and the band is column-local,
so a cached curve costs O(seeds × new episodes). A curve is keyed by its run's key and ``Spec``.

Memory ceiling: the process-wide ``CACHE`` holds at most ``RLINF_CURVE_CACHE_MB`` MiB (default
``BUDGET_MB`` = 256) of arrays, counted at their capacity (arrays grow by doubling, so up to twice
the filled part); least recently used curves are dropped first, and a curve larger than the whole
budget is returned but not kept. A curve of 50,000 episodes holds 4 float64 per episode (x, mean,
lo, hi), 1.6–3.2 MB, plus O(seeds × window) smoothing state. Not counted: arrays a caller still
holds after their curve was dropped or restarted.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rlinf.core import settings, stats
from rlinf.core.history import History

BUDGET_MB = 256
"""The default memory ceiling of ``CACHE`` in MiB; the RLINF_CURVE_CACHE_MB variable overrides it."""


class Curve(NamedTuple):
    """A learning curve at full resolution: each episode's x, and the mean and band across seeds."""

    x: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True)
class Spec:
    """What a curve summarises: a History array, the x axis, the smoothing and the band."""

    field: str
    """"returns", "lengths" or "entropy"."""
    x_axis: str
    """"steps" (mean cumulative environment steps over seeds) or anything else for episodes."""
    smoothing: str
    """"ema", "window", or anything else for none."""
    param: float | int | None
    """The EMA weight or the window (unused without smoothing)."""
    band: str


class _Entry:
    """One curve's columns so far, what extending it needs, and the fingerprint of its history."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.lock = threading.Lock()
        self.counted = 0
        """Bytes the cache has booked for this entry (read and written under the cache's lock)."""
        self.restart(0)

    def restart(self, n_seeds: int) -> None:
        """Forget every column; fresh arrays, so curves handed out earlier stay as they were."""
        self.n_seeds, self.n = n_seeds, 0
        self.columns = np.empty((4, 0))  # x, mean, lo, hi
        self.steps = np.zeros(n_seeds, dtype=np.int64)
        self.last = (np.zeros(0), np.zeros(0))
        if self.spec.smoothing == "ema":
            self.state = (np.zeros(n_seeds), np.zeros(n_seeds, dtype=np.int64))
        elif self.spec.smoothing == "window":
            self.state = (np.zeros((n_seeds, 1)), np.zeros((n_seeds, 1), dtype=np.int64))
        else:
            self.state = ()

    def continues(self, history: History) -> bool:
        """Whether ``history`` is the cached one, maybe grown: same seeds, at least as long, and the
        same raw values (the metric's and the lengths) in the last cached column."""
        if history.n_seeds != self.n_seeds or history.n < self.n:
            return False
        if self.n == 0:
            return True
        col = self.n - 1
        metric, lengths = self.last
        return np.array_equal(getattr(history, self.spec.field)[:, col], metric, equal_nan=True) and np.array_equal(
            history.lengths[:, col], lengths
        )

    def extend(self, history: History) -> None:
        """Summarise the columns ``history`` has beyond the cached ones."""
        start, stop = self.n, history.n
        if stop == start:
            return
        raw = getattr(history, self.spec.field)
        values = self._smooth(raw[:, start:stop].astype(np.float64))
        mean, lo, hi = stats.band(values, self.spec.band)
        if self.spec.x_axis == "steps":
            steps = self.steps[:, None] + np.cumsum(history.lengths[:, start:stop], axis=1)
            x, self.steps = steps.mean(axis=0), steps[:, -1]
        else:
            x = np.arange(start, stop, dtype=np.float64)
        if stop > self.columns.shape[1]:
            grown = np.empty((4, max(stop, 2 * self.columns.shape[1])))
            grown[:, :start] = self.columns[:, :start]
            self.columns = grown
        self.columns[:, start:stop] = x, mean, lo, hi
        self.last = (raw[:, stop - 1].copy(), history.lengths[:, stop - 1].copy())
        self.n = stop

    def _smooth(self, values: np.ndarray) -> np.ndarray:
        if self.spec.smoothing == "ema":
            values, *self.state = stats.smooth_ema_from(values, self.spec.param, *self.state)
        elif self.spec.smoothing == "window":
            values, *self.state = stats.moving_average_from(values, self.spec.param, *self.state)
        return values

    def curve(self) -> Curve:
        """Read-only views of the filled columns: later growth writes only past them."""
        filled = self.columns[:, : self.n]
        filled.flags.writeable = False
        return Curve(*filled)

    @property
    def nbytes(self) -> int:
        arrays = (self.columns, self.steps, *self.last, *self.state)
        return sum(a.nbytes for a in arrays)


class CurveCache:
    """A thread-safe LRU of curves bounded by ``budget_bytes`` (see the module docstring)."""

    def __init__(self, budget_bytes: int) -> None:
        if budget_bytes < 0:
            raise ValueError(f"the curve cache budget must be >= 0 bytes, got {budget_bytes}")
        self.budget_bytes = budget_bytes
        self._entries: OrderedDict[tuple[str, Spec], _Entry] = OrderedDict()
        self._lock = threading.Lock()
        self._bytes = 0

    def curve(self, key: str, history: History, spec: Spec) -> Curve:
        """The curve of ``history`` (the run called ``key``), extended from the cached one when
        ``history`` continues it, else recomputed from its first episode."""
        name = (key, spec)
        with self._lock:
            entry = self._entries.get(name)
            if entry is None:
                entry = self._entries[name] = _Entry(spec)
            self._entries.move_to_end(name)
        with entry.lock:  # one thread extends a curve at a time; other curves go on in parallel
            if not entry.continues(history):
                entry.restart(history.n_seeds)
            entry.extend(history)
            curve, size = entry.curve(), entry.nbytes
        with self._lock:
            if self._entries.get(name) is entry:  # not dropped meanwhile
                self._bytes += size - entry.counted
                entry.counted = size
            while self._bytes > self.budget_bytes:
                self._bytes -= self._entries.popitem(last=False)[1].counted
        return curve

    @property
    def nbytes(self) -> int:
        """Bytes of the curves kept, at their arrays' capacity."""
        with self._lock:
            return self._bytes

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)


CACHE = CurveCache(int(settings.later(settings.number, "RLINF_CURVE_CACHE_MB", BUDGET_MB) * 2**20))
"""The process-wide cache the dashboard's curves share (every session, every refresh)."""
