"""rlinf's own tabular gymnasium envs: a grid world built from a text layout, the multi-goal
world, and edited copies of known grid worlds (a cell changed while an agent learns).

Importing this module registers ``rlinf/GridWorld-v0`` and ``rlinf/MultiGoal-v0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from contextlib import closing
from dataclasses import dataclass
from io import StringIO
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.frozen_lake import MAPS
from gymnasium.envs.toy_text.utils import categorical_sample

from rlinf.core.errors import BadValue
from rlinf.core.mdp import GridGeometry, make_env

# Layout characters.
START = "S"
GOAL = "G"
CLIFF = "C"
HOLE = "H"
WALL = "#"
FLOOR = "."
CELL_CHARS = START + GOAL + CLIFF + HOLE + WALL + FLOOR

# (d_row, d_col) of each compass move; an action order spells the moves in action numbering.
MOVES = {"u": (-1, 0), "r": (0, 1), "d": (1, 0), "l": (0, -1)}
ACTION_ORDERS = ("urdl", "ldru")
""""urdl": 0 up, 1 right, 2 down, 3 left (CliffWalking); "ldru": 0 left, 1 down, 2 right,
3 up (FrozenLake). Both run round the compass, so actions a-1 and a+1 are perpendicular to a."""

CLIFF_LAYOUT = (
    "............",
    "............",
    "............",
    "SCCCCCCCCCCG",
)
"""gymnasium's CliffWalking-v1 world."""


def _lake(desc: Sequence[str]) -> tuple[str, ...]:
    """A FrozenLake map in layout characters (frozen ``F`` is floor)."""
    return tuple(row.replace("F", FLOOR) for row in desc)


FROZENLAKE4_LAYOUT = _lake(MAPS["4x4"])
"""gymnasium's FrozenLake-v1 world."""
FROZENLAKE8_LAYOUT = _lake(MAPS["8x8"])
"""gymnasium's FrozenLake8x8-v1 world."""

MULTIGOAL_SIZE = 9
MULTIGOAL_STEP_REWARD = -1.0
MULTIGOAL_GOAL_REWARD = 10.0
MULTIGOAL_MAX_STEPS = 200
GOAL_NAMES = ("north", "east", "south", "west")
"""The multi-goal world's goals, in the order of ``goal_rewards`` and :func:`goal_index`."""

EDIT_KINDS = ("floor", "cliff", "wall", "goal", "hole", "reward")
_EDIT_CHAR = {"floor": FLOOR, "cliff": CLIFF, "wall": WALL, "goal": GOAL, "hole": HOLE}


class GridWorldEnv(gym.Env):
    """
    A grid world drawn as text: CliffWalking, FrozenLake and their edited variants in one env.

    ## Description
    The `layout` is a tuple of equal-length strings, one character a cell:
    `S` start, `.` floor, `G` goal, `C` cliff, `H` hole, `#` wall. The agent starts on an `S`
    cell (uniformly if there are several) and moves one cell a step. A move off the grid or into
    a wall leaves the agent where it is, and that counts as entering its own cell again (so it
    pays what that cell pays), exactly as CliffWalking and FrozenLake treat the edge.

    With `is_slippery` the agent moves as intended or to either perpendicular side, a third
    each, listed in the order of actions `[(a - 1) % 4, a, (a + 1) % 4]` as gymnasium does.

    ## Action Space
    `Discrete(4)`, numbered by `action_order`: "urdl" is 0 up, 1 right, 2 down, 3 left
    (CliffWalking); "ldru" is 0 left, 1 down, 2 right, 3 up (FrozenLake).

    ## Observation Space
    `Discrete(rows * cols)`: the agent's cell as `row * cols + col`. The model `P` has rows for
    every cell, cliffs, walls and goals included, computed as if the agent stood there.

    ## Reward
    The reward is for the cell a move enters: `step_reward` for floor and start, `goal_reward`
    for a goal, `cliff_reward` for a cliff, `hole_reward` for a hole; `rewards[state]` replaces
    it for that one cell.

    ## Episode End
    Termination: entering a goal or a hole. Entering a cliff does not end the episode: the
    agent goes back to the start (CliffWalking's rule). Truncation comes from the
    `max_episode_steps` the env is made with.

    ## Arguments
    ```python
    gym.make("rlinf/GridWorld-v0", layout=CLIFF_LAYOUT, step_reward=-1, goal_reward=-1,
             cliff_reward=-100, hole_reward=0, rewards=None, is_slippery=False,
             success_rate=None, action_order="urdl", terminal_self_loops=False)
    ```
    * `success_rate`: with `is_slippery`, None moves each of the three ways with `1/3`
      (CliffWalking's arithmetic); a float `p` moves as intended with `p` and to each side with
      `(1 - p) / 2` (FrozenLake's arithmetic, which differs from 1/3 in the last bit).
    * `terminal_self_loops`: give goal and hole cells the row `(1.0, s, 0, True)` for every
      action, as FrozenLake does, instead of rows computed as if standing there.

    The defaults give CliffWalking-v1; `layout_spec` gives the arguments of other known worlds.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        layout: Sequence[str] = CLIFF_LAYOUT,
        render_mode: str | None = None,
        step_reward: float = -1.0,
        goal_reward: float = -1.0,
        cliff_reward: float = -100.0,
        hole_reward: float = 0.0,
        rewards: Mapping[int, float] | None = None,
        is_slippery: bool = False,
        success_rate: float | None = None,
        action_order: str = "urdl",
        terminal_self_loops: bool = False,
    ):
        self.layout = _check_layout(layout)
        if action_order not in ACTION_ORDERS:
            raise BadValue(f"action_order must be one of {ACTION_ORDERS}, got {action_order!r}")
        if success_rate is not None and not 0.0 <= success_rate <= 1.0:
            raise BadValue(f"success_rate must be in [0, 1] or None, got {success_rate}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BadValue(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.shape = (len(self.layout), len(self.layout[0]))
        self.nS = self.shape[0] * self.shape[1]
        self.nA = 4
        self.is_slippery = is_slippery
        self.success_rate = success_rate
        self.action_order = action_order
        self.terminal_self_loops = terminal_self_loops
        self._cells = np.array([c for row in self.layout for c in row])
        self._starts = tuple(int(s) for s in np.flatnonzero(self._cells == START))
        self._moves = np.array([MOVES[m] for m in action_order], dtype=np.int64)
        self._entry_reward = self._entry_rewards(step_reward, goal_reward, cliff_reward, hole_reward, rewards or {})

        self.P = {s: {a: self._transitions(s, a) for a in range(self.nA)} for s in range(self.nS)}
        self.initial_state_distrib = (self._cells == START).astype(np.float64)
        self.initial_state_distrib /= self.initial_state_distrib.sum()

        self.observation_space = spaces.Discrete(self.nS)
        self.action_space = spaces.Discrete(self.nA)
        self.render_mode = render_mode
        self.s = self._starts[0]
        self.lastaction: int | None = None

    def _entry_rewards(
        self, step: float, goal: float, cliff: float, hole: float, overrides: Mapping[int, float]
    ) -> np.ndarray:
        """float[S]: the reward for entering each cell, overrides applied last."""
        by_char = {START: step, FLOOR: step, WALL: step, GOAL: goal, CLIFF: cliff, HOLE: hole}
        reward = np.array([float(by_char[c]) for c in self._cells])
        for state, value in overrides.items():
            state = self._check_state(state, "rewards")
            if self._cells[state] == WALL:
                raise BadValue(f"rewards[{state}]: cell {state} is a wall, which is never entered; make it floor first")
            if not math.isfinite(value):
                raise BadValue(f"rewards[{state}] must be a finite number, got {value}")
            reward[state] = float(value)
        return reward

    def _check_state(self, state: Any, what: str) -> int:
        if not _is_int(state) or not 0 <= state < self.nS:
            raise BadValue(f"{what}: state {state!r} is not a cell (0..{self.nS - 1})")
        return int(state)

    def _transitions(self, s: int, a: int) -> list[tuple[float, int, float, bool]]:
        """P[s][a]: the outcomes of action ``a`` taken in cell ``s``."""
        return [row for row, _ in self._outcomes(s, a)]

    def _outcomes(self, s: int, a: int) -> list[tuple[tuple[float, int, float, bool], int]]:
        """Each outcome of ``a`` in ``s``: its row of P and the cell the move entered."""
        if self.terminal_self_loops and self._cells[s] in (GOAL, HOLE):
            return [((1.0, s, 0.0, True), s)]
        if not self.is_slippery:
            return self._land(s, a, 1.0)
        sides = ((a - 1) % 4, a, (a + 1) % 4)
        if self.success_rate is None:
            probs = (1 / 3, 1 / 3, 1 / 3)
        else:
            side = (1.0 - self.success_rate) / 2.0
            probs = (side, self.success_rate, side)
        return [out for b, p in zip(sides, probs) for out in self._land(s, b, p)]

    def _land(self, s: int, move: int, p: float) -> list[tuple[tuple[float, int, float, bool], int]]:
        """Outcomes of moving ``move`` from ``s`` with probability ``p``, each with the cell
        entered: a cliff splits it over the start cells."""
        target = self._target(s, move)
        cell, reward = self._cells[target], float(self._entry_reward[target])
        if cell == CLIFF:
            return [((p / len(self._starts), start, reward, False), target) for start in self._starts]
        return [((p, target, reward, bool(cell in (GOAL, HOLE))), target)]

    def entered_cells(self) -> np.ndarray:
        """int64[S, A, K]: the cell each outcome of P[s][a] entered, in P's order and padded
        with ``s`` as :func:`rlinf.core.mdp.compile_env` pads; it differs from the next state
        only where a cliff sent the agent back to a start. The reward is that cell's."""
        outcomes = [[[cell for _, cell in self._outcomes(s, a)] for a in range(self.nA)] for s in range(self.nS)]
        width = max(len(cells) for row in outcomes for cells in row)
        entered = np.repeat(np.arange(self.nS, dtype=np.int64)[:, None, None], self.nA, 1).repeat(width, 2)
        for s, row in enumerate(outcomes):
            for a, cells in enumerate(row):
                entered[s, a, : len(cells)] = cells
        return entered

    def _target(self, s: int, move: int) -> int:
        """The cell a move ends in: clipped at the edge, blocked by walls."""
        rows, cols = self.shape
        row, col = divmod(s, cols)
        d_row, d_col = self._moves[move]
        row2 = min(max(row + int(d_row), 0), rows - 1)
        col2 = min(max(col + int(d_col), 0), cols - 1)
        target = row2 * cols + col2
        return s if self._cells[target] == WALL else target

    def step(self, a: int):
        transitions = self.P[self.s][a]
        i = categorical_sample([t[0] for t in transitions], self.np_random)
        p, s, r, t = transitions[i]
        self.s = s
        self.lastaction = int(a)
        # truncation=False: the step limit is the TimeLimit wrapper's job
        return int(s), r, t, False, {"prob": p}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.s = int(categorical_sample(self.initial_state_distrib, self.np_random))
        self.lastaction = None
        return int(self.s), {"prob": 1}

    def render(self) -> str | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode: make the env with render_mode='ansi'"
            )
            return None
        return self._render_text()

    def _render_text(self) -> str:
        """The layout with the agent drawn as ``x``."""
        cols = self.shape[1]
        with closing(StringIO()) as out:
            for s, cell in enumerate(self._cells):
                out.write("x" if s == self.s else cell)
                if s % cols == cols - 1:
                    out.write("\n")
            return out.getvalue()

    def geometry(self) -> GridGeometry:
        """What a picture needs; cliffs and walls are unreachable (the agent never stands there)."""
        cells = self._cells
        return GridGeometry(
            shape=self.shape,
            start=self._starts,
            goals=tuple(int(s) for s in np.flatnonzero(cells == GOAL)),
            hazards=tuple(int(s) for s in np.flatnonzero((cells == CLIFF) | (cells == HOLE))),
            unreachable=(cells == CLIFF) | (cells == WALL),
            action_vectors=self._moves.astype(np.float64),
        )


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_layout(layout: Sequence[str]) -> tuple[str, ...]:
    """The layout as a tuple, or a one-line ValueError saying what is wrong with it."""
    if isinstance(layout, str) or not all(isinstance(row, str) for row in layout):
        raise BadValue("layout must be a sequence of strings, one per grid row")
    rows = tuple(layout)
    if not rows or not rows[0]:
        raise BadValue("layout must have at least one row and one column")
    if any(len(row) != len(rows[0]) for row in rows):
        raise BadValue(f"layout rows must all be {len(rows[0])} characters long")
    bad = sorted(set("".join(rows)) - set(CELL_CHARS))
    if bad:
        raise BadValue(f"layout has unknown characters {bad}: use only {CELL_CHARS!r}")
    if START not in "".join(rows):
        raise BadValue(f"layout needs at least one start cell {START!r}")
    return rows


def multigoal_layout(size: int = MULTIGOAL_SIZE) -> tuple[str, ...]:
    """The multi-goal world: start in the centre, a goal in the middle of each edge."""
    if not _is_int(size) or size < 3 or size % 2 == 0:
        raise BadValue(f"size must be an odd integer >= 3, got {size!r}")
    grid = [[FLOOR] * size for _ in range(size)]
    mid = size // 2
    grid[mid][mid] = START
    for state in multigoal_goals(size):
        row, col = divmod(state, size)
        grid[row][col] = GOAL
    return tuple("".join(row) for row in grid)


def multigoal_goals(size: int = MULTIGOAL_SIZE) -> tuple[int, int, int, int]:
    """The goal states of the multi-goal world, in :data:`GOAL_NAMES` order."""
    mid, last = size // 2, size - 1
    return (mid, mid * size + last, last * size + mid, mid * size)


def goal_index(state: int, size: int = MULTIGOAL_SIZE) -> int | None:
    """Which multi-goal goal (index into :data:`GOAL_NAMES`) ``state`` is, or None."""
    goals = multigoal_goals(size)
    return goals.index(int(state)) if int(state) in goals else None


class MultiGoalEnv(GridWorldEnv):
    """
    A tabular analogue of the multi-goal task of Haarnoja et al. (2017): four equally good goals.

    ## Description
    A `size` x `size` grid (odd, default 9) of floor. The agent starts in the centre; the goals
    are the midpoints of the four edges, north, east, south and west (:data:`GOAL_NAMES`),
    each `size // 2` steps away by a single straight path. The edge midpoints, not the corners,
    because they mirror Haarnoja's goals on the axes and because the first action then chooses
    the goal: a maximum-entropy policy at the start is uniform over the four moves (four modes
    plain to see) while a hard greedy policy commits to one of them.

    ## Action Space
    `Discrete(4)`: 0 up, 1 right, 2 down, 3 left (CliffWalking's numbering).

    ## Observation Space
    `Discrete(size * size)`: the agent's cell as `row * size + col`; the start is the centre.

    ## Reward
    `step_reward` (-1) for entering a floor or start cell; `goal_rewards[i]` (+10 each by
    default) for entering goal `i`. With gamma 0.95 a hard Q-learner's greedy path from the
    centre is worth -1 - 0.95 - 0.95**2 + 0.95**3 * 10 = 5.72, against -20 for wandering
    for ever, so it learns to go straight to a goal; and at beta = 1 the ln 4 of entropy a
    step cannot outweigh the goal, so a soft learner goes to the goals too, spread over all
    four. `goal_rewards=(10, 0, 0, 0)` is the fine-tuning variant: only north pays, but every
    goal still ends the episode.

    ## Episode End
    Termination: entering any goal. Truncation: 200 steps when made by id (a uniformly random
    walk from the centre of the 9x9 world reaches a goal in about 43 steps on average).

    ## Arguments
    ```python
    gym.make("rlinf/MultiGoal-v0", size=9, step_reward=-1, goal_rewards=(10, 10, 10, 10),
             is_slippery=False)
    ```
    """

    def __init__(
        self,
        render_mode: str | None = None,
        size: int = MULTIGOAL_SIZE,
        step_reward: float = MULTIGOAL_STEP_REWARD,
        goal_rewards: Sequence[float] = (MULTIGOAL_GOAL_REWARD,) * 4,
        is_slippery: bool = False,
    ):
        layout = multigoal_layout(size)
        if len(goal_rewards) != len(GOAL_NAMES):
            raise BadValue(f"goal_rewards needs one reward per goal {GOAL_NAMES}, got {len(goal_rewards)}")
        self.size = size
        self.goals = multigoal_goals(size)
        """Goal states in :data:`GOAL_NAMES` order."""
        super().__init__(
            layout,
            render_mode=render_mode,
            step_reward=step_reward,
            rewards=dict(zip(self.goals, (float(r) for r in goal_rewards))),
            is_slippery=is_slippery,
        )

    def goal_index(self, state: int) -> int | None:
        """Which goal (index into :data:`GOAL_NAMES`) ``state`` is, or None."""
        return goal_index(state, self.size)


@dataclass(frozen=True)
class CellEdit:
    """One change to one cell of a grid world, made by a dashboard user while an agent learns."""

    state: int
    """The cell, ``row * cols + col``."""
    kind: str
    """"floor", "cliff", "wall", "goal", "hole" (the cell becomes that), or "reward"."""
    reward: float | None = None
    """For kind "reward" only: the reward for entering the cell (its type stays)."""

    def __post_init__(self) -> None:
        if not _is_int(self.state) or self.state < 0:
            raise BadValue(f"edit state must be a cell index >= 0, got {self.state!r}")
        if self.kind not in EDIT_KINDS:
            raise BadValue(f"edit kind must be one of {EDIT_KINDS}, got {self.kind!r}")
        if self.kind == "reward":
            if self.reward is None or not _is_number(self.reward) or not math.isfinite(self.reward):
                raise BadValue(f"a 'reward' edit needs a finite reward for cell {self.state}, got {self.reward!r}")
        elif self.reward is not None:
            raise BadValue(f"only a 'reward' edit takes a reward; use kind='reward' to set cell {self.state}'s reward")

    def said(self) -> str:
        """What the cell becomes, in words: "cliff", or "reward −10 on entering" for a reward edit."""
        if self.kind == "reward":
            return f"reward {self.reward:g} on entering".replace("-", "−")
        return self.kind


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


_LAYOUT_SPECS: dict[str, dict[str, Any]] = {
    "CliffWalking-v1": {"layout": CLIFF_LAYOUT},
    "CliffWalkingSlippery-v1": {"layout": CLIFF_LAYOUT, "is_slippery": True},
    "FrozenLake-v1": {"layout": FROZENLAKE4_LAYOUT},
    "FrozenLake8x8-v1": {"layout": FROZENLAKE8_LAYOUT},
    "rlinf/MultiGoal-v0": {
        "layout": multigoal_layout(),
        "step_reward": MULTIGOAL_STEP_REWARD,
        "goal_reward": MULTIGOAL_GOAL_REWARD,
    },
    "rlinf/GridWorld-v0": {"layout": CLIFF_LAYOUT},
}
_FROZEN_LAKE_RULES = {
    "step_reward": 0.0,
    "goal_reward": 1.0,
    "hole_reward": 0.0,
    "is_slippery": True,
    "success_rate": 1.0 / 3.0,
    "action_order": "ldru",
    "terminal_self_loops": True,
}
for _lake_id in ("FrozenLake-v1", "FrozenLake8x8-v1"):
    _LAYOUT_SPECS[_lake_id].update(_FROZEN_LAKE_RULES)


def layout_spec(env_id: str) -> dict[str, Any]:
    """The :class:`GridWorldEnv` arguments whose model equals the registered env ``env_id``."""
    if env_id not in _LAYOUT_SPECS:
        raise BadValue(f"editing is supported on {', '.join(_LAYOUT_SPECS)}; not on {env_id!r}")
    return dict(_LAYOUT_SPECS[env_id])


def apply_edits(spec: Mapping[str, Any], edits: Sequence[CellEdit]) -> dict[str, Any]:
    """``spec`` (GridWorldEnv arguments) with ``edits`` applied in order, later edits winning.

    A type edit makes the cell plain (its reward override goes); a start cell keeps its start:
    only "floor" (which clears its override) and "reward" edits are allowed on it.
    """
    cells = [list(row) for row in _check_layout(spec["layout"])]
    rows, cols = len(cells), len(cells[0])
    rewards = dict(spec.get("rewards") or {})
    for edit in edits:
        if not isinstance(edit, CellEdit):
            raise BadValue(f"edits must be CellEdit objects, got {edit!r}")
        if edit.state >= rows * cols:
            raise BadValue(f"edit state {edit.state} is not a cell (0..{rows * cols - 1})")
        row, col = divmod(edit.state, cols)
        cell = cells[row][col]
        if edit.kind == "reward":
            if cell == WALL:
                raise BadValue(f"cell {edit.state} is a wall, which is never entered; make it floor first")
            rewards[edit.state] = float(edit.reward)
            continue
        if cell == START and edit.kind != "floor":
            raise BadValue(f"cell {edit.state} is the start: it cannot become a {edit.kind}; edit another cell")
        cells[row][col] = START if cell == START else _EDIT_CHAR[edit.kind]
        rewards.pop(edit.state, None)
    return {**spec, "layout": tuple("".join(row) for row in cells), "rewards": rewards or None}


def make_edited_env(env_id: str, edits: Sequence[CellEdit] = ()) -> gym.Env:
    """The env ``env_id`` with ``edits`` applied to its cells.

    No edits: the registered env itself (``make_env(env_id)``). With edits:
    ``gym.make("rlinf/GridWorld-v0", ...)`` on the edited layout with ``env_id``'s step limit,
    so ``compile_env`` names it "rlinf/GridWorld-v0" and ``env.spec.kwargs`` rebuild it.
    """
    if not edits:
        return make_env(env_id)
    kwargs = apply_edits(layout_spec(env_id), edits)
    max_steps = gym.spec(env_id).max_episode_steps
    return make_env("rlinf/GridWorld-v0", max_episode_steps=max_steps, **kwargs)


def _register() -> None:
    """Register rlinf's ids once (a re-import must not warn about overriding them)."""
    ids = {
        "rlinf/GridWorld-v0": ("rlinf.core.envs:GridWorldEnv", None),
        "rlinf/MultiGoal-v0": ("rlinf.core.envs:MultiGoalEnv", MULTIGOAL_MAX_STEPS),
    }
    for env_id, (entry_point, max_steps) in ids.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)


_register()
