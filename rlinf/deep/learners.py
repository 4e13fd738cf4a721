"""The four deep learners behind one small interface, so the CLI, the studies and the page build
any of them by name: pure ``init``/``run`` for :mod:`rlinf.deep.driver`, and ``act`` — the policy
without exploration (greedy for DQN, softmax(β·Q) for soft DQN, the tanh-Gaussian for SAC,
tanh(mean) for TD3) — for rollouts."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import jax
import jax.numpy as jnp

from rlinf.deep import continuous, dqn, sac, td3
from rlinf.deep.functional import World
from rlinf.deep.settings import ALGOS, DEFAULT_BETA

DISCRETE = ("dqn", "soft-dqn")
SOFT = ("soft-dqn", "sac")
"""Learners whose policy is a Boltzmann / maximum-entropy one."""


@dataclass(frozen=True)
class Learner:
    algo: str
    world: World
    cfg: Any
    init: Callable
    run: Callable
    act: Callable[[Any, jax.Array, jax.Array], jax.Array]
    """``act(carry_of_one_seed, obs[n, obs_dim], key) -> action[n, ...]``: the policy without exploration."""

    @property
    def iterations(self) -> int:
        return self.cfg.iterations

    @property
    def beta(self) -> float | None:
        if self.algo == "soft-dqn":
            return self.cfg.beta
        return self.cfg.beta if self.algo == "sac" and not self.cfg.autotune else None


def config(algo: str, **overrides: Any) -> Any:
    """The algorithm's config with ``overrides`` (unknown names raise TypeError)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}: choose one of {', '.join(ALGOS)}")
    if algo in DISCRETE:
        base = dqn.Config(beta=DEFAULT_BETA if algo == "soft-dqn" else None)
        if algo == "dqn":
            overrides.pop("beta", None)
        return replace(base, **overrides)
    return replace(continuous.Config(beta=DEFAULT_BETA), **overrides)


def build(algo: str, world: World, cfg: Any) -> Learner:
    """The learner ``algo`` on ``world`` with ``cfg`` (from :func:`config`)."""
    if (algo in DISCRETE) != (world.n_actions > 0):
        kind = "discrete" if algo in DISCRETE else "continuous"
        raise ValueError(f"{algo} needs a world with {kind} actions")
    if algo in DISCRETE:
        init, run, q = dqn.make(world, cfg)

        def act(carry, obs, key):
            return jax.random.categorical(key, dqn.policy_logits(cfg, q(carry.params, obs)))

    elif algo == "sac":
        init, run, policy = sac.make(world, cfg)

        def act(carry, obs, key):
            return policy(carry.actor, obs, key)[0]

    else:
        init, run, policy = td3.make(world, cfg)

        def act(carry, obs, key):
            del key
            return policy(carry.actor, obs)

    return Learner(algo, world, cfg, init, run, act)


def rollout_fn(learner: Learner, n: int) -> Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]:
    """A jitted ``roll(carry, key)``: ``n`` episodes of every seed in ``carry`` from the world's start,
    acting by the policy without exploration. Returns goal[seeds, n] (−1: none) and
    positions[seeds, n, max_steps + 1, obs_dim], frozen after the episode ends."""
    world = learner.world

    def one_seed(c, k):
        k_reset, k_act = jax.random.split(k)
        states, obs = jax.vmap(world.reset)(jax.random.split(k_reset, n))

        def step(loop, k_t):
            states, obs, goal, alive = loop
            action = learner.act(c, obs, k_t)
            new_states, out = jax.vmap(world.step)(states, action)
            goal = jnp.where(alive & (out.goal >= 0), out.goal, goal)
            new_obs = jnp.where(alive[:, None], out.obs, obs)
            alive = alive & ~(out.terminated | out.truncated)
            return (new_states, new_obs, goal, alive), new_obs

        start = (states, obs, jnp.full(n, -1, jnp.int32), jnp.ones(n, bool))
        (_, _, goal, _), path = jax.lax.scan(step, start, jax.random.split(k_act, world.max_steps))
        return goal, jnp.concatenate([obs[None], path], axis=0).swapaxes(0, 1)

    @jax.jit
    def roll(carry: Any, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        seeds = jax.tree.leaves(carry)[0].shape[0]
        return jax.vmap(one_seed)(carry, jax.random.split(key, seeds))

    return roll
