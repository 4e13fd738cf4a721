"""The pure-function env interface the deep learners train on (PureJaxRL's design: the env runs
inside the jitted scan), and the auto-reset every learner steps it through.

A world is a frozen dataclass (hashable, so jit treats it as a constant) with

    reset(key) -> (state, obs)
    step(state, action) -> (state, Step)

both pure and ``jax.vmap``-able. Dynamics are deterministic given the action (the multi-goal
world and CliffWalking are); randomness enters through reset only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp


class Step(NamedTuple):
    """What one step returns besides the new state."""

    obs: jax.Array
    """float32[obs_dim]: the observation after the step (before any reset)."""
    reward: jax.Array
    terminated: jax.Array
    """bool: the episode ended in the world (no bootstrap)."""
    truncated: jax.Array
    """bool: the step cap cut it (the learner still bootstraps)."""
    goal: jax.Array
    """int32: the goal reached on this step, −1 if none."""


class World(Protocol):
    obs_dim: int
    n_actions: int
    """Discrete actions; 0 for a continuous world."""
    act_dim: int
    """Continuous action dimensions; 0 for a discrete world."""
    max_steps: int

    def reset(self, key: jax.Array) -> tuple[Any, jax.Array]: ...

    def step(self, state: Any, action: jax.Array) -> tuple[Any, Step]: ...


class Transition(NamedTuple):
    """One replay row (and one logged step)."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    done: jax.Array
    """terminated or truncated: the episode ended here (for logging)."""
    goal: jax.Array


class Log(NamedTuple):
    """What every learner logs of one vector step, per env (the episodes table is built from it)."""

    reward: jax.Array
    done: jax.Array
    terminated: jax.Array
    goal: jax.Array
    epsilon: jax.Array
    """The ε of ε-uniform exploration; NaN for a learner that does not explore by ε (SAC, TD3)."""
    entropy: jax.Array
    """Entropy (nats) of the policy without exploration at the state acted in: exact for (soft)
    DQN; SAC's −log π(a|s) of the action taken (a one-sample estimate); NaN for TD3."""


def learn_when(ready: jax.Array, learn: Callable[[Any, jax.Array], Any], carry: Any, key: jax.Array) -> Any:
    """``learn(carry, key)`` if ``ready`` else ``carry``, for a carry with a replay ``buffer`` the
    update reads but never writes. The buffer enters the branch as a closed-over input, not as a
    branch output: under ``jax.vmap`` over seeds a ``lax.cond`` becomes a select of its outputs,
    and selecting the whole replay (megabytes) every step cost a fifth of SAC's update rate."""
    buffer = carry.buffer

    def branch(c: Any, k: jax.Array) -> Any:
        return learn(c._replace(buffer=buffer), k)._replace(buffer=None)

    out = jax.lax.cond(ready, branch, lambda c, _: c, carry._replace(buffer=None), key)
    return out._replace(buffer=buffer)


def step_autoreset(world: World, state: Any, obs: jax.Array, action: jax.Array, key: jax.Array):
    """Step ``world``; when the episode ends, start the next one from ``reset(key)``. Returns the
    state and observation to act on next and the transition as it really happened (its
    ``next_obs`` is the last observation of an ended episode, never the reset one)."""
    new_state, out = world.step(state, action)
    reset_state, reset_obs = world.reset(key)
    done = out.terminated | out.truncated
    next_state = jax.tree.map(lambda a, b: jnp.where(done, a, b), reset_state, new_state)
    next_obs = jnp.where(done, reset_obs, out.obs)
    transition = Transition(obs, action, out.reward, out.obs, out.terminated, done, out.goal)
    return next_state, next_obs, transition
