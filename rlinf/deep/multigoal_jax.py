"""The multi-goal world (:mod:`rlinf.deep.multigoal_env`) as pure JAX functions, step for step the
same float32 arithmetic as the gymnasium env, so a seed block trains inside one jitted program."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from rlinf.deep import multigoal_env as mg
from rlinf.deep.functional import Step


class State(NamedTuple):
    position: jax.Array
    """float32[2]."""
    t: jax.Array
    """int32: steps taken in this episode."""


@dataclass(frozen=True)
class MultiGoal:
    """The functional twin of ``rlinf/MultiGoalContinuous-v0`` (``discrete=False``) and
    ``rlinf/MultiGoalDiscrete-v0`` (``discrete=True``), with the same arguments."""

    discrete: bool = False
    actuation_cost: float = mg.ACTUATION_COST
    distance_cost: float = mg.DISTANCE_COST
    distance_power: int = mg.DISTANCE_POWER
    goal_reward: float = mg.GOAL_REWARD
    init_sigma: float = mg.INIT_SIGMA
    max_steps: int = mg.MAX_STEPS
    only_goal: int | None = None
    """The fine-tuning variant: only this goal (an index of ``GOALS``) exists — it alone ends the
    episode, pays and is measured to; the other three are plain floor."""

    obs_dim: int = 2

    @property
    def n_actions(self) -> int:
        return len(mg.MOVES) if self.discrete else 0

    @property
    def act_dim(self) -> int:
        return 0 if self.discrete else 2

    def at(self, position: jax.Array) -> State:
        """The state standing at ``position`` with no step taken (rollouts from a chosen point)."""
        return State(jnp.asarray(position, jnp.float32), jnp.int32(0))

    def reset(self, key: jax.Array) -> tuple[State, jax.Array]:
        start = self.init_sigma * jax.random.normal(key, (2,), jnp.float32)
        position = jnp.clip(start, -mg.BOUND, mg.BOUND)
        return State(position, jnp.int32(0)), position

    def velocity(self, action: jax.Array) -> jax.Array:
        if self.discrete:
            return jnp.asarray(mg.MOVES)[action]
        return jnp.clip(action.astype(jnp.float32), -1.0, 1.0)

    def step(self, state: State, action: jax.Array) -> tuple[State, Step]:
        velocity = self.velocity(action)
        position = jnp.clip(state.position + velocity, -mg.BOUND, mg.BOUND)
        distances = jnp.sqrt(jnp.sum((position - jnp.asarray(mg.GOALS)) ** 2, axis=1))
        if self.only_goal is not None:
            distances = jnp.where(jnp.arange(4) == self.only_goal, distances, jnp.inf)
        nearest = jnp.min(distances)
        reached = nearest < mg.GOAL_RADIUS
        goal = jnp.where(reached, jnp.argmin(distances), -1).astype(jnp.int32)
        reward = -self.actuation_cost * jnp.sum(velocity**2) - self.distance_cost * nearest**self.distance_power
        reward = reward + jnp.where(reached, self.goal_reward, 0.0)
        t = state.t + 1
        return State(position, t), Step(position, reward, reached, (t >= self.max_steps) & ~reached, goal)
