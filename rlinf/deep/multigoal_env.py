"""Haarnoja et al. 2017's multi-goal world (their Fig. 1, the study's Fig. 4.1) as gymnasium envs.

Numpy only: importing this module never needs JAX. :mod:`rlinf.deep.multigoal_jax` is its pure-JAX
twin (the same arithmetic in float32, step for step), which the deep learners train on.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

BOUND = 7.0
"""The plane is [−BOUND, BOUND]²; positions are clipped to it."""
GOALS = np.array([[5.0, 0.0], [0.0, 5.0], [-5.0, 0.0], [0.0, -5.0]], dtype=np.float32)
"""The four goals, counter-clockwise from east (the goal index used in every report)."""
GOAL_NAMES = ("east", "north", "west", "south")
"""Names of :data:`GOALS`, in their order."""
GOAL_RADIUS = 1.0
"""A position closer than this to a goal reaches it (strictly, as rllab's ``dist < threshold``)."""
GOAL_REWARD = 10.0
ACTUATION_COST = 30.0
"""rllab / softqlearning / rlkit's coefficient (the figure's); see the class docstring."""
DISTANCE_COST = 1.0
DISTANCE_POWER = 2
"""The reference code penalises the *squared* distance to the nearest goal (``np.sum((x - g)**2)``)."""
INIT_SIGMA = 0.1
MAX_STEPS = 30
"""Haarnoja's path length; the registered ids truncate here."""
MOVES = np.array(
    [[0.0, 0.0]] + [[math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)] for k in range(8)], dtype=np.float32
)
"""The discrete version's 9 actions: stay, then unit moves counter-clockwise from east (E, NE, N, …, SE)."""
MOVES[np.abs(MOVES) < 1e-7] = 0.0


def step_reward(
    position: np.ndarray, action: np.ndarray, actuation_cost: float, distance_cost: float, distance_power: int
) -> float:
    """−actuation·|a|² − distance·(distance to the nearest goal)^power, for the position after the move."""
    nearest = float(np.min(np.sqrt(np.sum((position - GOALS) ** 2, axis=1))))
    return float(-actuation_cost * np.sum(action**2) - distance_cost * nearest**distance_power)


class MultiGoalContinuousEnv(gym.Env):
    """
    A point in the plane that can end at any of four equally paying goals.

    ## Description
    The world of Haarnoja et al. 2017 ("Reinforcement Learning with Deep Energy-Based
    Policies", Fig. 1), after rllab's and softqlearning's ``MultiGoalEnv``: a 2-D point starts
    near the origin, and four goals sit at (5, 0), (0, 5), (−5, 0), (0, −5). The world is
    symmetric under quarter turns, so an optimal policy may reach any goal: a soft
    (maximum-entropy) agent should keep all four, a hard one needs only one.

    ## Action Space
    `Box(-1, 1, (2,), float32)`: the velocity. Actions outside are clipped, and the clipped
    action is what the actuation cost is charged on.

    ## Observation Space
    `Box(-7, 7, (2,), float32)`: the position, x' = clip(x + a, −7, 7).

    ## Starting State
    x ~ N(0, 0.1²) in each coordinate, clipped to the plane.

    ## Reward
    Per step, for the position after the move: −actuation_cost·|a|² −
    distance_cost·(distance to the nearest goal)^distance_power, plus goal_reward on the step
    that reaches a goal.

    ## Episode End
    Termination: the position is closer than 1 to a goal (``info["goal"]`` says which, −1
    otherwise). Truncation: after 30 steps (the registered id's `max_episode_steps`).

    ## Arguments
    ```python
    gym.make("rlinf/MultiGoalContinuous-v0", actuation_cost=30.0, distance_cost=1.0,
             distance_power=2, goal_reward=10.0, init_sigma=0.1)
    ```
    The defaults are the reference code's (rllab / softqlearning / rlkit: actuation 30,
    squared distance), the code that drew the figure the study reprints. softlearning's
    lighter actuation 1 makes every goal cheap to reach and the four modes easy; 30 makes
    speed expensive (a full step costs 30, as much as standing 5.5 from a goal for one
    step), so paths bend towards the nearest goal and commitment matters. The study's
    ``1·distance`` is ``distance_power=1``.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        actuation_cost: float = ACTUATION_COST,
        distance_cost: float = DISTANCE_COST,
        distance_power: int = DISTANCE_POWER,
        goal_reward: float = GOAL_REWARD,
        init_sigma: float = INIT_SIGMA,
    ):
        for name, value in (("actuation_cost", actuation_cost), ("distance_cost", distance_cost)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if distance_power not in (1, 2):
            raise ValueError(f"distance_power must be 1 or 2, got {distance_power}")
        if not (math.isfinite(init_sigma) and init_sigma >= 0):
            raise ValueError(f"init_sigma must be a finite number >= 0, got {init_sigma}")
        self.actuation_cost = float(actuation_cost)
        self.distance_cost = float(distance_cost)
        self.distance_power = int(distance_power)
        self.goal_reward = float(goal_reward)
        self.init_sigma = float(init_sigma)
        self.observation_space = spaces.Box(-BOUND, BOUND, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.position = np.zeros(2, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = self.np_random.normal(0.0, self.init_sigma, size=2).astype(np.float32)
        self.position = np.clip(start, -BOUND, BOUND).astype(np.float32)
        return self.position.copy(), {"goal": -1}

    def _velocity(self, action: Any) -> np.ndarray:
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)

    def step(self, action: Any):
        velocity = self._velocity(action)
        self.position = np.clip(self.position + velocity, -BOUND, BOUND).astype(np.float32)
        reward = step_reward(self.position, velocity, self.actuation_cost, self.distance_cost, self.distance_power)
        distances = np.sqrt(np.sum((self.position - GOALS) ** 2, axis=1))
        goal = int(np.argmin(distances)) if float(np.min(distances)) < GOAL_RADIUS else -1
        if goal >= 0:
            reward += self.goal_reward
        return self.position.copy(), reward, goal >= 0, False, {"goal": goal}


class MultiGoalDiscreteEnv(MultiGoalContinuousEnv):
    """
    The multi-goal world with nine actions, for DQN and soft DQN.

    ## Description
    :class:`MultiGoalContinuousEnv` with its velocity chosen from :data:`MOVES`. A Boltzmann
    policy over nine actions can put weight on several goals at once, which a unimodal
    Gaussian cannot.

    ## Action Space
    `Discrete(9)`: 0 stays, 1–8 move a distance 1 at 0°, 45°, …, 315° (counter-clockwise from east).

    ## Observation Space
    As the continuous world's.

    ## Reward
    As the continuous world's: a move costs actuation_cost (|a| = 1), staying costs nothing.

    ## Episode End
    As the continuous world's.

    ## Arguments
    ```python
    gym.make("rlinf/MultiGoalDiscrete-v0", actuation_cost=30.0, distance_cost=1.0,
             distance_power=2, goal_reward=10.0, init_sigma=0.1)
    ```
    """

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self.action_space = spaces.Discrete(len(MOVES))

    def _velocity(self, action: Any) -> np.ndarray:
        if not self.action_space.contains(int(action)) or int(action) != action:
            raise ValueError(f"action must be an int in 0..{len(MOVES) - 1}, got {action!r}")
        return MOVES[int(action)]


def register() -> None:
    """Register the two ids once (a re-import must not warn about overriding them)."""
    ids = {
        "rlinf/MultiGoalContinuous-v0": "rlinf.deep.multigoal_env:MultiGoalContinuousEnv",
        "rlinf/MultiGoalDiscrete-v0": "rlinf.deep.multigoal_env:MultiGoalDiscreteEnv",
    }
    for env_id, entry_point in ids.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=MAX_STEPS)
