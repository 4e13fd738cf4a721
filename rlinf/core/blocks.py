"""Every core: the seeds of a chunk trained by one worker per core, each seed on private memory.

``train_chunk`` on many seeds hands consecutive seeds to consecutive threads, and their xoshiro
states (32 bytes a seed) share a 64-byte cache line that both cores write on every step: the
line bounces between the cores and two cores train slower than one. Here each worker copies the
next seed into its own padded scratch arrays (a cache line of slack on each side), trains it
there with a one-seed ``train_chunk`` (which runs on the calling thread, the kernel releasing
the GIL) and copies it back when the whole chunk succeeded. Seeds are independent streams, so
the result is bit for bit the one-thread result, whatever the number of workers.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.core.mdp import TabularMDP

CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
"""Cores this process may run on: the default number of workers."""
_POOL = ThreadPoolExecutor(max_workers=CORES, thread_name_prefix="rlinf-core")
"""One process-wide pool: concurrent runs queue for the cores instead of oversubscribing them."""
_CACHE_LINE = 64


def train_blocks(
    mdp: TabularMDP,
    state: AgentState,
    hyper: Hyper,
    n_episodes: int,
    cancel: np.ndarray | None = None,
    *,
    workers: int | None = None,
) -> ChunkResult | None:
    """``train_chunk`` with every core busy: same arguments, same result, same all-or-nothing
    rule (``state`` unchanged when cancelled, None returned; DivergenceError re-raised).

    ``workers`` (default: every core) workers each take the next untrained seed.
    """
    n_seeds = state.q.shape[0]
    flag = np.zeros(1, dtype=np.uint8) if cancel is None else cancel
    if workers == 1:  # one core: no cache line to share, so no scratch copies (a small chunk's Python is its cost)
        return train_chunk(mdp, state, hyper, n_episodes, flag, threads=False)
    staged = state.copy()
    chunks: list[ChunkResult | None] = [None] * n_seeds
    failures: list[BaseException] = []
    order = itertools.count()

    def work() -> None:
        scratch = AgentState(
            _padded(state.q.shape[1:], np.float64),
            _padded((4,), np.uint64),
            _padded(state.visits.shape[1:], np.int64),
            state.episode,
        )
        while not failures and (i := next(order)) < n_seeds:
            scratch.q[...], scratch.rng[...], scratch.visits[...] = state.q[i], state.rng[i], state.visits[i]
            scratch.episode = state.episode
            try:
                chunk = train_chunk(mdp, _one_seed(scratch), hyper, n_episodes, flag)
            except BaseException as exc:
                failures.append(exc)
                return
            if chunk is None:
                return
            chunks[i] = chunk
            staged.q[i], staged.rng[i], staged.visits[i] = scratch.q, scratch.rng, scratch.visits

    n_workers = max(1, min(workers or CORES, n_seeds))
    if n_workers == 1:
        work()
    else:
        for future in [_POOL.submit(work) for _ in range(n_workers)]:
            future.result()
    if failures:
        raise failures[0]
    if any(chunk is None for chunk in chunks):
        return None
    state.q[...], state.rng[...], state.visits[...] = staged.q, staged.rng, staged.visits
    state.episode += n_episodes
    return stack_chunks(chunks)


class Lanes:
    """At most ``width`` of the tasks given here on the pool at once, the rest queued here in
    order: a study that hands over hundreds of blocks leaves room on the pool, between its
    blocks, for other users of the cores (a live run's chunks)."""

    def __init__(self, width: int = CORES) -> None:
        self._width = width
        self._lock = threading.Lock()
        self._pending: deque[tuple[Future, Callable, tuple]] = deque()
        self._running = 0

    def submit(self, fn: Callable, *args) -> Future:
        """``fn(*args)`` when a lane is free; its Future can be cancelled until then."""
        future: Future = Future()
        with self._lock:
            self._pending.append((future, fn, args))
        self._start()
        return future

    def _start(self) -> None:
        with self._lock:
            while self._running < self._width and self._pending:
                future, fn, args = self._pending.popleft()
                if future.set_running_or_notify_cancel():
                    self._running += 1
                    _POOL.submit(self._run, future, fn, args)

    def _run(self, future: Future, fn: Callable, args: tuple) -> None:
        try:
            future.set_result(fn(*args))
        except BaseException as exc:
            future.set_exception(exc)
        finally:
            with self._lock:
                self._running -= 1
            self._start()


def padded_fresh(mdp: TabularMDP, seeds: list[int]) -> AgentState:
    """``AgentState.fresh`` on padded arrays: a thread training it shares no cache line with another."""
    fresh = AgentState.fresh(mdp, seeds)
    state = AgentState(*(_padded(a.shape, a.dtype) for a in (fresh.q, fresh.rng, fresh.visits)))
    state.q[...], state.rng[...], state.visits[...] = fresh.q, fresh.rng, fresh.visits
    return state


def stack_chunks(chunks: list[ChunkResult]) -> ChunkResult:
    """One ChunkResult of several seed groups trained over the same episodes (seed order kept)."""
    first = chunks[0]
    return ChunkResult(
        episode0=first.episode0,
        returns=np.concatenate([c.returns for c in chunks]),
        lengths=np.concatenate([c.lengths for c in chunks]),
        truncated=np.concatenate([c.truncated for c in chunks]),
        entropy=np.concatenate([c.entropy for c in chunks]),
        epsilon=first.epsilon,
    )


def _one_seed(scratch: AgentState) -> AgentState:
    """A one-seed view of the scratch arrays (train_chunk updates it in place)."""
    return AgentState(scratch.q[None], scratch.rng[None], scratch.visits[None], scratch.episode)


def _padded(shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """Zeros with a cache line of slack on each side, so no other thread's data shares its lines."""
    pad = _CACHE_LINE // np.dtype(dtype).itemsize
    size = int(np.prod(shape))
    return np.zeros(size + 2 * pad, dtype=dtype)[pad : pad + size].reshape(shape)
