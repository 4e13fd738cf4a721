"""Training a seed block as one compiled program: ``init`` and ``run`` vmapped over seeds (the seed
is a batch dimension), ``run`` jitted once per chunk length, called chunk by chunk so a progress
bar, a page or a Stop button sees the run between chunks (SB3's callback: return False to stop)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import jax
import numpy as np


@functools.lru_cache(maxsize=64)
def _compiled(fn: Callable, n: int | None) -> Callable:
    """``fn`` (``run`` with ``n`` iterations, or ``init`` for None) vmapped and jitted, kept, so
    the seed blocks of one learner (cells, chunks) trace and compile it once per shape."""
    return jax.jit(jax.vmap(fn if n is None else partial(fn, n=n)))


Callback = Callable[[int, Any, Any], bool]
"""``on_chunk(iterations_done, carry, chunk_log) -> keep_going``."""


def seed_keys(seeds: Sequence[int]) -> jax.Array:
    """One PRNG key per seed: ``jax.random.key(seed)``, so seed s trains the same in any block."""
    return jax.vmap(jax.random.key)(np.asarray(list(seeds), dtype=np.uint32))


def train(
    init: Callable,
    run: Callable,
    seeds: Sequence[int],
    iterations: int,
    *,
    chunk: int = 1_000,
    on_chunk: Callback | None = None,
    carry: Any = None,
) -> tuple[Any, Any]:
    """Run ``iterations`` vector steps for every seed; returns the final carry and the logs
    (numpy, leading axes [seed, iteration, ...]). A ``carry`` given continues that run."""
    if carry is None:
        carry = _compiled(init, None)(seed_keys(seeds))
    logs = []
    done = 0
    while done < iterations:
        n = min(chunk, iterations - done)
        carry, log = _compiled(run, n)(carry)
        log = jax.tree.map(np.asarray, log)
        logs.append(log)
        done += n
        if on_chunk is not None and not on_chunk(done, carry, log):
            break
    joined = jax.tree.map(lambda *parts: np.concatenate(parts, axis=1), *logs) if logs else None
    return carry, joined
