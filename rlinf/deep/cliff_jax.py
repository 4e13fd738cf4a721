"""CliffWalking as pure JAX functions with one-hot or (row, col) features, built from rlinf's own
compiled model of ``CliffWalking-v1`` (``rlinf.core.mdp.compile_env``), the arrays rlinf.solve
solves: a learner on these features and the exact solver see the same MDP.

Gymnasium's semantics, kept: actions 0 up, 1 right, 2 down, 3 left; start 36; entering the goal
(47) terminates; the cliff gives −100 and sends the agent back to 36 *without* ending the
episode. Nothing else ends it, so every world has a step cap (``max_steps``, a truncation that
still bootstraps).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.deep.functional import Step

FEATURES = ("onehot", "rowcol")
"""One-hot over the 48 cells (a network on it is a table), or (row/3, col/11) in [0, 1]²."""
STARTS = ("start", "uniform")
"""Episodes start at gymnasium's start cell, or at a uniformly drawn cell the agent can stand in
(exploring starts: the fixed point is the same, every state gets data)."""


class State(NamedTuple):
    cell: jax.Array
    """int32: row*12 + col."""
    t: jax.Array


@dataclass(frozen=True)
class Cliff:
    """A deterministic tabular MDP (by default CliffWalking-v1) stepped from its dense arrays."""

    features: str = "onehot"
    max_steps: int = 100
    start: str = "start"
    env_id: str = "CliffWalking-v1"

    def __post_init__(self) -> None:
        if self.features not in FEATURES:
            raise ValueError(f"features must be one of {FEATURES}, got {self.features!r}")
        if self.start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, got {self.start!r}")
        if not self.max_steps >= 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")

    @cached_property
    def mdp(self) -> TabularMDP:
        mdp = compile_env(self.env_id)
        if not mdp.deterministic:
            raise ValueError(f"{self.env_id} is not deterministic: the functional cliff steps deterministic models")
        return mdp

    @cached_property
    def standable(self) -> np.ndarray:
        """int[n]: the cells an agent can stand in (entered by a non-terminating step, or a start)."""
        mdp = self.mdp
        entered = np.zeros(mdp.n_states, dtype=bool)
        entered[mdp.next_state[~mdp.terminated & (mdp.prob > 0)]] = True
        return np.flatnonzero((entered | (mdp.start > 0)) & ~mdp.terminal)

    @property
    def n_states(self) -> int:
        return self.mdp.n_states

    @property
    def n_actions(self) -> int:
        return self.mdp.n_actions

    @property
    def act_dim(self) -> int:
        return 0

    @property
    def obs_dim(self) -> int:
        return self.n_states if self.features == "onehot" else 2

    def observe(self, cell: jax.Array) -> jax.Array:
        if self.features == "onehot":
            return jax.nn.one_hot(cell, self.n_states, dtype=jnp.float32)
        rows, cols = self.mdp.grid.shape
        row, col = jnp.divmod(cell, cols)
        return jnp.stack([row / (rows - 1), col / (cols - 1)]).astype(jnp.float32)

    def at(self, cell: int) -> State:
        return State(jnp.int32(cell), jnp.int32(0))

    def reset(self, key: jax.Array) -> tuple[State, jax.Array]:
        if self.start == "uniform":
            cell = jax.random.choice(key, jnp.asarray(self.standable, jnp.int32))
        else:
            cell = jax.random.choice(key, self.n_states, p=jnp.asarray(self.mdp.start, jnp.float32)).astype(jnp.int32)
        return State(cell, jnp.int32(0)), self.observe(cell)

    def step(self, state: State, action: jax.Array) -> tuple[State, Step]:
        mdp = self.mdp
        cell = jnp.asarray(mdp.next_state[:, :, 0], jnp.int32)[state.cell, action]
        reward = jnp.asarray(mdp.reward[:, :, 0], jnp.float32)[state.cell, action]
        terminated = jnp.asarray(mdp.terminated[:, :, 0])[state.cell, action]
        t = state.t + 1
        goal = jnp.where(terminated, 0, -1).astype(jnp.int32)
        return State(cell, t), Step(self.observe(cell), reward, terminated, (t >= self.max_steps) & ~terminated, goal)
