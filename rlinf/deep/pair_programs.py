"""The compiled programs of one learner on the page's multi-goal run: init, a chunk of training,
rollouts from the start and the QFPolicyPlotter probe, built once per shape and kept for the
process, so a second Start (or a β change, which is data in the carry) compiles nothing."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rlinf.deep import continuous, learners
from rlinf.deep.multigoal_jax import MultiGoal
from rlinf.deep.nets import tanh_gaussian

PROBES = ((0.0, 0.0), (-2.5, -2.5), (2.5, 2.5))
"""Probe states of Q(s, ·), softqlearning's QFPolicyPlotter defaults for its multi-goal example."""
ACTION_GRID = np.linspace(-1.0, 1.0, 31, dtype=np.float32)
"""Each action axis of the probe's contour."""
PROBE_SAMPLES = 64
"""Policy samples drawn at each probe state (SAC; TD3 acts deterministically: one point)."""


@dataclass(frozen=True)
class Shape:
    """What fixes the compiled programs (β is not here: SAC's α = 1/β lives in the carry)."""

    algo: str
    seeds: int
    chunk: int
    num_envs: int
    hidden: tuple[int, ...]
    batch_size: int
    learning_starts: int
    rollouts: int


@dataclass(frozen=True)
class Programs:
    learner: learners.Learner
    init: Callable[[jax.Array], Any]
    """``init(keys[seeds]) -> carry`` (vmapped, jitted)."""
    chunk: Callable[[Any], tuple[Any, Any]]
    """``chunk(carry) -> (carry, log[seed, iteration, env])``, ``Shape.chunk`` vector steps."""
    roll: Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]
    """``roll(carry, key) -> (goal[seeds, n], positions[seeds, n, steps + 1, 2])``."""
    probe: Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]
    """``probe(carry, key) -> (q[probes, a_y, a_x], actions[probes, samples, 2])`` of seed 0."""


def with_alpha(carry: Any, beta: float) -> Any:
    """The carry with SAC's entropy weight α = 1/β for every seed (the next chunk uses it)."""
    return carry._replace(log_alpha=jnp.full_like(carry.log_alpha, np.log(1.0 / beta)))


_built: dict[Shape, Programs] = {}
_locks: dict[Shape, threading.Lock] = {}
_guard = threading.Lock()


def programs(shape: Shape) -> Programs:
    """The programs of ``shape``, compiled: the first caller builds and runs each once on a
    throwaway carry (seconds of XLA compile); later callers, on any thread, wait for it or reuse it."""
    with _guard:
        lock = _locks.setdefault(shape, threading.Lock())
    with lock:
        if shape not in _built:
            _built[shape] = _compiled(_build(shape), shape)
        return _built[shape]


def all_programs(shapes: list[Shape]) -> list[Programs]:
    """:func:`programs` of every shape, one after another: compiling them side by side on two
    threads was slower here (57 s one after another, 90 s side by side, on two shared cores)."""
    return [programs(shape) for shape in shapes]


def _compiled(p: Programs, shape: Shape) -> Programs:
    carry = p.init(jax.vmap(jax.random.key)(np.arange(shape.seeds, dtype=np.uint32)))
    carry, _ = p.chunk(carry)
    jax.block_until_ready((p.roll(carry, jax.random.key(0)), p.probe(carry, jax.random.key(0))))
    return p


def _build(shape: Shape) -> Programs:
    cfg = learners.config(
        shape.algo,
        steps=shape.chunk * shape.num_envs,
        num_envs=shape.num_envs,
        hidden=shape.hidden,
        batch_size=shape.batch_size,
        learning_starts=shape.learning_starts,
    )
    learner = learners.build(shape.algo, MultiGoal(), cfg)
    nets = continuous.nets(learner.world, cfg)
    grid = jnp.stack(jnp.meshgrid(ACTION_GRID, ACTION_GRID), axis=-1)  # [a_y, a_x, 2]: a_x varies along a row

    def probe_one(carry: Any, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        seed0 = jax.tree.map(lambda x: x[0], carry)
        obs = jnp.asarray(PROBES, jnp.float32)
        at = jnp.broadcast_to(obs[:, None, None, :], (len(PROBES), *grid.shape[:2], 2))
        actions = jnp.broadcast_to(grid, at.shape)
        q = jnp.min(nets.q(seed0.critics, at, actions), axis=0)
        mean, log_std = nets.actor.apply(seed0.actor, obs)
        if shape.algo == "sac":
            many = jnp.broadcast_to(mean[:, None], (len(PROBES), PROBE_SAMPLES, 2))
            log_std = jnp.broadcast_to(log_std[:, None], many.shape)
            samples = tanh_gaussian(many, log_std, key)[0]
        else:
            samples = jnp.tanh(mean)[:, None]
        return q, samples

    return Programs(
        learner=learner,
        init=jax.jit(jax.vmap(learner.init)),
        chunk=jax.jit(jax.vmap(partial(learner.run, n=shape.chunk))),
        roll=learners.rollout_fn(learner, shape.rollouts),
        probe=jax.jit(probe_one),
    )
