"""A replay buffer as a pytree of fixed-size arrays (a ring), so adding and sampling run inside jit."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from rlinf.deep.functional import Transition


class Buffer(NamedTuple):
    data: Transition
    """Each field with a leading axis of the buffer's capacity."""
    pointer: jax.Array
    """int32: where the next row goes."""
    count: jax.Array
    """int32: rows filled so far (at most the capacity)."""


def empty(example: Transition, capacity: int) -> Buffer:
    """A buffer of ``capacity`` rows shaped like ``example`` (one unbatched transition)."""
    data = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example)
    return Buffer(data, jnp.int32(0), jnp.int32(0))


def add(buffer: Buffer, rows: Transition) -> Buffer:
    """Append a batch of transitions (leading axis: the envs of one step), overwriting the oldest."""
    capacity = jax.tree.leaves(buffer.data)[0].shape[0]
    n = jax.tree.leaves(rows)[0].shape[0]
    where = (buffer.pointer + jnp.arange(n)) % capacity
    data = jax.tree.map(lambda store, x: store.at[where].set(x), buffer.data, rows)
    return Buffer(data, (buffer.pointer + n) % capacity, jnp.minimum(buffer.count + n, capacity))


def sample(buffer: Buffer, key: jax.Array, batch: int) -> Transition:
    """``batch`` rows drawn uniformly with replacement from the filled part."""
    index = jax.random.randint(key, (batch,), 0, jnp.maximum(buffer.count, 1))
    return jax.tree.map(lambda store: store[index], buffer.data)
