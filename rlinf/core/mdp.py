"""A gymnasium env with a ``P`` table compiled once into dense arrays, plus grid geometry.

Every learner and solver in rlinf reads these arrays instead of calling ``env.step``: the
model is computed once up front, and compiled kernels can sample from it without Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from rlinf.core.errors import UserError

# Arrow direction of each action as (d_row, d_col), per env family.
_URDL = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.float64)  # CliffWalking
_LDRU = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.float64)  # FrozenLake


class EnvError(UserError, ValueError):
    """An env that cannot be compiled (unknown id, no ``P`` table, ...)."""


@dataclass(frozen=True)
class GridGeometry:
    """What a picture of a grid world needs; states are ``row * cols + col``."""

    shape: tuple[int, int]
    """(rows, cols) of the grid."""
    start: tuple[int, ...]
    """States the episode can start in."""
    goals: tuple[int, ...]
    """Cells whose entry ends the episode well."""
    hazards: tuple[int, ...]
    """Cliff cells and holes."""
    unreachable: np.ndarray
    """bool[S]: cells the agent never stands in (cliff cells); masked in pictures."""
    action_vectors: np.ndarray
    """float[A, 2]: the (d_row, d_col) each action points to, for arrows."""
    edited: tuple[tuple[int, str], ...] = ()
    """(state, what it became) of each cell a user edited: pictures mark them."""

    def row_col(self, state: int) -> tuple[int, int]:
        return divmod(int(state), self.shape[1])


@dataclass(frozen=True)
class TabularMDP:
    """Dense model: for each (state, action, outcome k) a probability, next state, reward, end flag.

    Outcomes beyond an action's real ones are padded with probability 0.
    """

    env_id: str
    prob: np.ndarray
    """float64[S, A, K]."""
    next_state: np.ndarray
    """int64[S, A, K]."""
    reward: np.ndarray
    """float64[S, A, K]."""
    terminated: np.ndarray
    """bool[S, A, K]."""
    start: np.ndarray
    """float64[S]: the start distribution."""
    terminal: np.ndarray
    """bool[S]: states that only a terminating step enters (their value is 0)."""
    grid: GridGeometry | None
    max_episode_steps: int | None
    """The step limit gymnasium registers for the env, if any."""

    @property
    def n_states(self) -> int:
        return self.prob.shape[0]

    @property
    def n_actions(self) -> int:
        return self.prob.shape[1]

    @property
    def deterministic(self) -> bool:
        return bool(np.all((self.prob == 0) | (self.prob == 1)))

    @property
    def prob_cumulative(self) -> np.ndarray:
        """float64[S, A, K]: running sums of ``prob``, the last forced to exactly 1."""
        cum = np.cumsum(self.prob, axis=2)
        cum[:, :, -1] = 1.0
        return cum

    @property
    def start_cumulative(self) -> np.ndarray:
        cum = np.cumsum(self.start)
        cum[-1] = 1.0
        return cum


def check_env_id(env_id: object) -> str:
    """``env_id`` if it is an id registered in this process, else EnvError (one line).

    The one gate for env ids from outside (an imported file, a URL, a form, a flag): gymnasium
    imports ``module`` for an id written ``module:Env-v0``, so such ids, and any id not already
    registered, are refused before anything is imported, made or built."""
    if not isinstance(env_id, str) or ":" in env_id or env_id not in gym.registry:
        shown = " ".join(str(env_id)[:80].split())
        raise EnvError(
            f"unknown env {shown!r}: give a registered id such as CliffWalking-v1 "
            "(ids of the form module:Env are refused)"
        )
    return env_id


def make_env(env_id: str, **kwargs) -> gym.Env:
    """``gym.make`` of a registered id (:func:`check_env_id`) with a one-line error. rlinf's own
    ids (rlinf/...) are registered by importing the package (``rlinf/__init__.py`` imports
    ``rlinf.core.envs``), so this module never imports the envs that import it."""
    check_env_id(env_id)
    try:
        return gym.make(env_id, **kwargs)
    except (gym.error.Error, ImportError) as exc:  # a registered env's missing extra, e.g. box2d
        reason = " ".join(str(exc).split())  # gymnasium echoes the id, newlines and all
        raise EnvError(f"env {env_id!r} cannot be made: {reason}") from None


def compile_env(env: gym.Env | str) -> TabularMDP:
    """Compile ``env.unwrapped.P`` (toy-text layout) into a :class:`TabularMDP`."""
    if isinstance(env, str):
        env = make_env(env)
    env_id = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
    base = env.unwrapped
    table = getattr(base, "P", None)
    if not isinstance(table, dict):
        raise EnvError(
            f"env {env_id!r} has no transition table: rlinf needs env.unwrapped.P "
            "(dict state -> action -> [(prob, next_state, reward, terminated)])"
        )
    if not isinstance(env.observation_space, gym.spaces.Discrete) or not isinstance(
        env.action_space, gym.spaces.Discrete
    ):
        raise EnvError(f"env {env_id!r} needs Discrete observation and action spaces")
    n_s, n_a = int(env.observation_space.n), int(env.action_space.n)
    n_k = max(len(table[s][a]) for s in range(n_s) for a in range(n_a))
    prob = np.zeros((n_s, n_a, n_k))
    next_state = np.zeros((n_s, n_a, n_k), dtype=np.int64)
    reward = np.zeros((n_s, n_a, n_k))
    terminated = np.zeros((n_s, n_a, n_k), dtype=bool)
    for s in range(n_s):
        for a in range(n_a):
            for k, (p, s2, r, done) in enumerate(table[s][a]):
                prob[s, a, k], next_state[s, a, k] = p, s2
                reward[s, a, k], terminated[s, a, k] = r, done
            next_state[s, a, len(table[s][a]) :] = s
    prob /= prob.sum(axis=2, keepdims=True)
    start = np.asarray(getattr(base, "initial_state_distrib", None), dtype=np.float64)
    if start.shape != (n_s,):
        raise EnvError(f"env {env_id!r} has no initial_state_distrib of length {n_s}")
    entered_by_end = np.zeros(n_s, dtype=bool)
    entered_by_end[next_state[terminated & (prob > 0)]] = True
    entered_otherwise = np.zeros(n_s, dtype=bool)
    entered_otherwise[next_state[~terminated & (prob > 0)]] = True
    terminal = entered_by_end & ~entered_otherwise & (start == 0)
    max_steps = env.spec.max_episode_steps if env.spec is not None else None
    return TabularMDP(
        env_id=env_id,
        prob=prob,
        next_state=next_state,
        reward=reward,
        terminated=terminated,
        start=start / start.sum(),
        terminal=terminal,
        grid=_grid_geometry(base, n_s, n_a, next_state, prob, start),
        max_episode_steps=max_steps,
    )


def _grid_geometry(base, n_s, n_a, next_state, prob, start) -> GridGeometry | None:
    """Geometry for the grid worlds we know how to draw; None for others (e.g. Taxi)."""
    if hasattr(base, "geometry"):
        return base.geometry()
    entered = np.zeros(n_s, dtype=bool)
    entered[next_state[prob > 0]] = True
    starts = tuple(int(s) for s in np.flatnonzero(start))
    name = type(base).__name__
    if name == "CliffWalkingEnv":
        rows, cols = base.shape
        cliff = tuple(int(s) for s in np.flatnonzero(base._cliff.ravel()))
        return GridGeometry(
            shape=(rows, cols),
            start=starts,
            goals=(rows * cols - 1,),
            hazards=cliff,
            unreachable=~entered & (start == 0),
            action_vectors=_URDL,
        )
    if name == "FrozenLakeEnv":
        desc = np.asarray(base.desc).astype(str)
        flat = desc.ravel()
        return GridGeometry(
            shape=desc.shape,
            start=starts,
            goals=tuple(int(s) for s in np.flatnonzero(flat == "G")),
            hazards=tuple(int(s) for s in np.flatnonzero(flat == "H")),
            unreachable=~entered & (start == 0),
            action_vectors=_LDRU,
        )
    return None
