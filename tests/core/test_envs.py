"""rlinf.core.envs against gymnasium's own envs: same models, same API, edits that do what they say."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlinf.core.envs import (
    CLIFF_LAYOUT,
    FROZENLAKE4_LAYOUT,
    GOAL_NAMES,
    CellEdit,
    GridWorldEnv,
    MultiGoalEnv,
    goal_index,
    layout_spec,
    make_edited_env,
    multigoal_goals,
)
from rlinf.core.mdp import compile_env, make_env
from rlinf.core.rollout import ending, play

FIELDS = ("prob", "next_state", "reward", "terminated", "start")
CLIFF_START = 36


def assert_same_model(ours: gym.Env, theirs: gym.Env | str) -> None:
    a, b = compile_env(ours), compile_env(theirs)
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_cliff_layout_is_cliff_walking():
    assert_same_model(GridWorldEnv(layout=CLIFF_LAYOUT), "CliffWalking-v1")


def test_slippery_cliff_layout_is_cliff_walking_slippery():
    env = GridWorldEnv(layout=CLIFF_LAYOUT, is_slippery=True)
    assert_same_model(env, "CliffWalkingSlippery-v1")


def test_frozen_lake_layout_is_frozen_lake():
    env = GridWorldEnv(
        layout=FROZENLAKE4_LAYOUT,
        step_reward=0,
        goal_reward=1,
        hole_reward=0,
        action_order="ldru",
        is_slippery=True,
        success_rate=1 / 3,
        terminal_self_loops=True,
    )
    assert_same_model(env, "FrozenLake-v1")


@pytest.mark.parametrize("env_id", ["CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "FrozenLake8x8-v1"])
def test_layout_spec_reproduces_gymnasium_env(env_id):
    ours = GridWorldEnv(**layout_spec(env_id))
    assert_same_model(ours, env_id)
    theirs = compile_env(env_id).grid
    geo = ours.geometry()
    assert geo.shape == theirs.shape
    assert geo.start == theirs.start
    assert geo.goals == theirs.goals
    assert geo.hazards == theirs.hazards
    np.testing.assert_array_equal(geo.unreachable, theirs.unreachable)
    np.testing.assert_array_equal(geo.action_vectors, theirs.action_vectors)


def test_layout_spec_multigoal_matches_registered_env():
    assert_same_model(GridWorldEnv(**layout_spec("rlinf/MultiGoal-v0")), "rlinf/MultiGoal-v0")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"layout": CLIFF_LAYOUT, "is_slippery": True},
        {**layout_spec("FrozenLake-v1")},
        {"layout": ("S.#.", ".C.H", "#..G"), "rewards": {1: 5.0}, "is_slippery": True},
    ],
)
def test_step_agrees_with_p(kwargs):
    env = GridWorldEnv(**kwargs)
    rng = np.random.default_rng(0)
    s, info = env.reset(seed=1)
    assert env.initial_state_distrib[s] > 0 and info == {"prob": 1}
    for _ in range(3000):
        a = int(rng.integers(4))
        s2, r, terminated, truncated, info = env.step(a)
        outcomes = [o for o in env.P[s][a] if o[1] == s2 and o[2] == r and o[3] == terminated]
        assert outcomes and all(o[0] > 0 for o in outcomes), (s, a, s2, r, terminated)
        assert info["prob"] in {o[0] for o in outcomes} and not truncated
        s = env.reset()[0] if terminated else s2


def test_step_is_reproducible_with_seed():
    def rollout(seed):
        env = GridWorldEnv(is_slippery=True)
        env.reset(seed=seed)
        return [env.step(t % 4)[:2] for t in range(50)]

    assert rollout(3) == rollout(3)


@pytest.mark.parametrize("env_id", ["rlinf/MultiGoal-v0", "rlinf/GridWorld-v0"])
def test_check_env_passes(env_id):
    check_env(gym.make(env_id).unwrapped)
    check_env(gym.make(env_id, render_mode="ansi").unwrapped)


@pytest.mark.filterwarnings("ignore:.*Not able to test alternative render modes")
def test_check_env_passes_for_direct_instances():
    check_env(MultiGoalEnv(goal_rewards=(10, 0, 0, 0)))
    check_env(GridWorldEnv(layout=("S.#", ".CG"), render_mode="ansi"))


def test_render_ansi_draws_the_agent():
    env = GridWorldEnv(render_mode="ansi")
    env.reset(seed=0)
    assert env.render().splitlines() == [*CLIFF_LAYOUT[:3], "x" + CLIFF_LAYOUT[3][1:]]


def bfs_distances(env: GridWorldEnv, start: int) -> dict[int, int]:
    """Fewest steps from start to each cell, through non-terminating moves."""
    dist, queue = {start: 0}, deque([start])
    while queue:
        s = queue.popleft()
        for a in range(env.nA):
            for p, s2, _, done in env.P[s][a]:
                if p > 0 and s2 not in dist:
                    dist[s2] = dist[s] + 1
                    if not done:
                        queue.append(s2)
    return dist


def test_multigoal_goals_equally_rewarded_and_far():
    made = gym.make("rlinf/MultiGoal-v0")
    assert made.spec.max_episode_steps == 200
    env = made.unwrapped
    (start,) = env.geometry().start
    size = env.size
    assert divmod(start, size) == (size // 2, size // 2)
    assert env.goals == multigoal_goals(size) and len(env.goals) == len(GOAL_NAMES) == 4
    assert sorted(env.goals) == list(env.geometry().goals)
    rewards = {r for s in env.P for a in env.P[s] for _, s2, r, _ in env.P[s][a] if s2 in env.goals}
    assert rewards == {10.0}
    manhattan = {abs(g // size - start // size) + abs(g % size - start % size) for g in env.goals}
    assert manhattan == {size // 2}
    bfs = bfs_distances(env, start)
    assert {bfs[g] for g in env.goals} == {size // 2}
    assert [goal_index(g) for g in env.goals] == [0, 1, 2, 3]
    assert env.goal_index(start) is None and goal_index(start) is None


def test_multigoal_geometry_names_goals_in_order():
    north, east, south, west = multigoal_goals(9)
    assert divmod(north, 9) == (0, 4) and divmod(east, 9) == (4, 8)
    assert divmod(south, 9) == (8, 4) and divmod(west, 9) == (4, 0)


def test_multigoal_one_paying_goal_still_ends_episodes():
    env = MultiGoalEnv(goal_rewards=(10, 0, 0, 0))
    ends = {(s2, r) for s in env.P for a in env.P[s] for _, s2, r, done in env.P[s][a] if done}
    north, east, south, west = env.goals
    assert ends == {(north, 10.0), (east, 0.0), (south, 0.0), (west, 0.0)}


def test_hard_values_of_multigoal_lead_to_a_goal():
    """Value iteration (gamma 0.95): the greedy path from the centre reaches a goal in 4 steps."""
    mdp = compile_env("rlinf/MultiGoal-v0")
    v = np.zeros(mdp.n_states)
    for _ in range(500):
        q = (mdp.prob * (mdp.reward + 0.95 * ~mdp.terminated * v[mdp.next_state])).sum(axis=2)
        v = q.max(axis=1)
    s, steps, done = int(np.flatnonzero(mdp.start)[0]), 0, False
    while not done and steps < 20:
        a = int(q[s].argmax())
        s, done, steps = int(mdp.next_state[s, a, 0]), bool(mdp.terminated[s, a, 0]), steps + 1
    assert done and steps == 4 and goal_index(s) is not None


def test_geometry_of_a_layout_with_everything():
    env = GridWorldEnv(layout=("S.#.", ".C.H", "#..G"), action_order="ldru")
    geo = env.geometry()
    assert geo.shape == (3, 4) and geo.start == (0,) and geo.goals == (11,)
    assert geo.hazards == (5, 7)
    assert set(np.flatnonzero(geo.unreachable)) == {2, 5, 8}
    np.testing.assert_array_equal(geo.action_vectors, [[0, -1], [1, 0], [0, 1], [-1, 0]])
    assert compile_env(env).grid.hazards == geo.hazards


def test_walls_block_and_holes_end():
    env = GridWorldEnv(layout=("S.#.", ".C.H", "#..G"), hole_reward=-5)
    right, down = 1, 2
    assert env.P[1][right] == [(1.0, 1, -1.0, False)]  # wall at 2: stay, step reward
    assert env.P[4][down] == [(1.0, 4, -1.0, False)]  # wall at 8
    assert env.P[6][right] == [(1.0, 7, -5.0, True)]  # hole
    assert env.P[4][right] == [(1.0, 0, -100.0, False)]  # cliff: back to start


def test_cliff_sends_back_to_every_start():
    env = GridWorldEnv(layout=("S.S", ".C."))
    assert env.P[1][2] == [(0.5, 0, -100.0, False), (0.5, 2, -100.0, False)]
    np.testing.assert_array_equal(env.initial_state_distrib, [0.5, 0, 0.5, 0, 0, 0])


def test_no_edits_gives_the_real_env():
    env = make_edited_env("CliffWalking-v1")
    assert type(env.unwrapped).__name__ == "CliffWalkingEnv"


def test_edit_floor_to_cliff():
    up = 0
    env = make_edited_env("CliffWalking-v1", [CellEdit(state=12, kind="cliff")])
    assert env.spec.id == "rlinf/GridWorld-v0"
    assert env.unwrapped.P[24][up] == [(1.0, CLIFF_START, -100.0, False)]
    assert 12 in env.unwrapped.geometry().hazards
    env.reset(seed=0)
    env.unwrapped.s = 24
    assert env.step(up)[:3] == (CLIFF_START, -100.0, False)
    mdp = compile_env(env)
    assert mdp.env_id == "rlinf/GridWorld-v0" and mdp.grid.unreachable[12]


def test_edit_cliff_to_floor():
    right = 1
    env = make_edited_env("CliffWalking-v1", [CellEdit(37, "floor")]).unwrapped
    assert env.P[CLIFF_START][right] == [(1.0, 37, -1.0, False)]
    assert not env.geometry().unreachable[37] and 37 not in env.geometry().hazards


def test_edit_reward_changes_entering_reward():
    up = 0
    env = make_edited_env("CliffWalking-v1", [CellEdit(24, "reward", reward=3.5)]).unwrapped
    assert env.P[CLIFF_START][up] == [(1.0, 24, 3.5, False)]
    env = make_edited_env("CliffWalking-v1", [CellEdit(47, "reward", reward=50)]).unwrapped
    assert env.P[35][2] == [(1.0, 47, 50.0, True)]


def test_later_edits_win():
    edits = [CellEdit(24, "reward", reward=3.5), CellEdit(24, "wall"), CellEdit(24, "floor")]
    assert_same_model(make_edited_env("CliffWalking-v1", edits), "CliffWalking-v1")


def test_edited_world_keeps_step_limit_and_rebuilds_from_spec():
    env = make_edited_env("FrozenLake-v1", [CellEdit(5, "floor")])
    assert env.spec.max_episode_steps == 100
    assert_same_model(gym.make(env.spec), env)
    assert env.unwrapped.P[1][1][1] == (1 / 3, 5, 0.0, False)


def test_edited_multigoal_goal_becomes_floor():
    north = multigoal_goals()[0]
    env = make_edited_env("rlinf/MultiGoal-v0", [CellEdit(north, "floor")])
    assert env.spec.max_episode_steps == 200
    assert env.unwrapped.geometry().goals == tuple(sorted(multigoal_goals()[1:]))


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: CellEdit(3, "lava"), "edit kind must be one of"),
        (lambda: CellEdit(-1, "floor"), "cell index >= 0"),
        (lambda: CellEdit(3, "reward"), "needs a finite reward"),
        (lambda: CellEdit(3, "reward", reward=float("nan")), "needs a finite reward"),
        (lambda: CellEdit(3, "floor", reward=1.0), "only a 'reward' edit takes a reward"),
        (lambda: make_edited_env("CliffWalking-v1", [CellEdit(48, "wall")]), "not a cell"),
        (lambda: make_edited_env("CliffWalking-v1", [CellEdit(36, "cliff")]), "is the start"),
        (lambda: make_edited_env("CliffWalking-v1", [CellEdit(36, "goal")]), "is the start"),
        (lambda: make_edited_env("CliffWalking-v1", [CellEdit(36, "wall")]), "is the start"),
        (
            lambda: make_edited_env("CliffWalking-v1", [CellEdit(5, "wall"), CellEdit(5, "reward", reward=1)]),
            "is a wall",
        ),
        (lambda: make_edited_env("Taxi-v3", [CellEdit(0, "wall")]), "editing is supported on"),
        (lambda: layout_spec("Taxi-v3"), "editing is supported on"),
        (lambda: GridWorldEnv(layout=("S..", "..")), "rows must all be"),
        (lambda: GridWorldEnv(layout=("S.X",)), "unknown characters"),
        (lambda: GridWorldEnv(layout=("...",)), "start cell"),
        (lambda: GridWorldEnv(action_order="uldr"), "action_order must be"),
        (lambda: GridWorldEnv(rewards={99: 1.0}), "not a cell"),
        (lambda: MultiGoalEnv(size=8), "odd integer"),
        (lambda: MultiGoalEnv(goal_rewards=(1, 2)), "one reward per goal"),
    ],
)
def test_bad_input_raises_one_line_value_error(build, message):
    with pytest.raises(ValueError, match=message) as info:
        build()
    assert "\n" not in str(info.value)


def test_make_env_knows_rlinf_ids():
    assert make_env("rlinf/GridWorld-v0").unwrapped.layout == CLIFF_LAYOUT
    assert make_env("rlinf/GridWorld-v0").spec.max_episode_steps is None


def test_an_episode_that_ends_in_a_hole_is_not_said_to_reach_the_goal():
    """FrozenLake is slippery: a good policy ends most episodes at the goal and some in a hole;
    the words follow the state the episode ended in (both end with terminated = True)."""
    mdp = compile_env("FrozenLake-v1")
    pi = np.zeros((mdp.n_states, mdp.n_actions))
    pi[np.arange(16), [0, 3, 3, 3, 0, 0, 0, 0, 3, 1, 0, 0, 0, 2, 1, 0]] = 1.0  # the known good one
    said = {}
    for seed in range(60):
        episode = play(mdp, pi, seed=seed, max_steps=300)
        last = int(episode.states[-1])
        said.setdefault(ending(mdp, episode, cap=300), set()).add(last)
    assert said["reached the goal"] == {15}
    holes = [text for text in said if text.startswith("ended in a hazard")]
    assert holes and all(said[t] <= {5, 7, 11, 12} for t in holes)
    assert ending(mdp, play(mdp, pi, seed=0, max_steps=1), cap=1) == "was cut at 1 steps"  # 0's neighbours: 0, 1, 4
