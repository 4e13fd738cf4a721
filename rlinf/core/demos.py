"""Demonstrations: episodes someone played (a person on the Play page, or a stored agent), as
steps ``demo_id, episode, t, state, action, reward, next_state`` (a public CSV contract).

A demonstration set is checked against the world it claims to come from before anything is
fitted to it: every step must be one the world can make (the action exists, the state is one
an agent can stand in, ``next_state`` and ``reward`` are an outcome of that action there), each
episode starts where the world starts, its steps chain, and nothing follows a terminating step.
Only the actions given the states carry information about the player; the outcomes are the
world's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP
from rlinf.core.rollout import sample_rows

DEMO_COLUMNS = ("demo_id", "episode", "t", "state", "action", "reward", "next_state")
"""One row per step: ``t`` counts from 0 within (demo_id, episode); ``reward`` is the env's."""
MAX_EPISODE_STEPS = 500
"""Longest episode a demonstration set keeps (the Play page cuts an episode there)."""
MAX_EPISODES = 500
"""Most episodes in one demonstration set."""
MAX_SET_STEPS = 100_000
"""Most steps in one demonstration set (a file or a stored set)."""


class DemoError(UserError, ValueError):
    """Steps that are not a demonstration of the world named; the message is one line."""


@dataclass(frozen=True)
class Demos:
    """Steps as columns (see :data:`DEMO_COLUMNS`), sorted by demo_id, episode, t."""

    demo_id: np.ndarray
    """object[N]: text."""
    episode: np.ndarray
    t: np.ndarray
    state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    """float64[N]."""
    next_state: np.ndarray

    @classmethod
    def from_table(cls, table: Mapping[str, np.ndarray]) -> Demos:
        """The steps of a column table, sorted (a file may list them in any order)."""
        cols = {c: np.asarray(table[c]) for c in DEMO_COLUMNS}
        order = np.lexsort((cols["t"], cols["episode"], cols["demo_id"].astype(str)))
        return cls(
            demo_id=cols["demo_id"].astype(object)[order],
            reward=cols["reward"].astype(np.float64)[order],
            **{c: cols[c].astype(np.int64)[order] for c in DEMO_COLUMNS if c not in ("demo_id", "reward")},
        )

    def table(self) -> dict[str, np.ndarray]:
        return {c: getattr(self, c) for c in DEMO_COLUMNS}

    @property
    def n_steps(self) -> int:
        return len(self.t)

    def episode_keys(self) -> np.ndarray:
        """int64[N]: the index of each step's (demo_id, episode) among the episodes, in order."""
        if not self.n_steps:
            return np.zeros(0, dtype=np.int64)
        ids = self.demo_id.astype(str)
        new = np.ones(self.n_steps, dtype=bool)
        new[1:] = (ids[1:] != ids[:-1]) | (self.episode[1:] != self.episode[:-1])
        return np.cumsum(new) - 1

    @property
    def n_episodes(self) -> int:
        keys = self.episode_keys()
        return int(keys[-1]) + 1 if keys.size else 0

    def counts(self, n_states: int, n_actions: int) -> np.ndarray:
        """int64[S, A]: how often each action was taken in each state (all the likelihood needs)."""
        out = np.zeros((n_states, n_actions), dtype=np.int64)
        np.add.at(out, (self.state, self.action), 1)
        return out

    def episode_counts(self, n_states: int, n_actions: int) -> np.ndarray:
        """int64[E, S, A]: :meth:`counts` of each episode on its own."""
        out = np.zeros((self.n_episodes, n_states, n_actions), dtype=np.int64)
        np.add.at(out, (self.episode_keys(), self.state, self.action), 1)
        return out

    def select(self, mask: np.ndarray) -> Demos:
        return Demos(**{c: getattr(self, c)[mask] for c in DEMO_COLUMNS})


def empty() -> Demos:
    return Demos.from_table({c: np.zeros(0, dtype=object if c == "demo_id" else np.int64) for c in DEMO_COLUMNS})


def from_steps(steps: object, demo_id: str = "played", *, max_steps: int = MAX_EPISODE_STEPS) -> Demos:
    """One episode from ``[[state, action, reward, next_state], ...]`` as a browser sends it
    (untrusted: DemoError unless every step is four numbers, three of them whole); its world
    still has to :func:`check` it."""
    if not isinstance(steps, list) or not 1 <= len(steps) <= max_steps:
        raise DemoError(f"an episode is a list of 1 to {max_steps} steps")
    rows = []
    for i, step in enumerate(steps):
        if not (
            isinstance(step, list)
            and len(step) == 4
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in step)
            and all(float(step[j]).is_integer() and abs(step[j]) < 2**31 for j in (0, 1, 3))
        ):
            raise DemoError(f"step {i + 1} is not [state, action, reward, next_state]")
        rows.append((int(step[0]), int(step[1]), float(step[2]), int(step[3])))
    state, action, reward, next_state = (np.array(c) for c in zip(*rows))
    n = len(rows)
    return Demos.from_table(
        {
            "demo_id": np.full(n, demo_id, dtype=object),
            "episode": np.zeros(n, dtype=np.int64),
            "t": np.arange(n),
            "state": state,
            "action": action,
            "reward": reward.astype(np.float64),
            "next_state": next_state,
        }
    )


def standing_states(mdp: TabularMDP) -> np.ndarray:
    """bool[S]: states an agent can stand in and act from: reachable from a start by some
    actions, not terminal (a cliff cell, which sends the agent back, is never stood in)."""
    step = np.zeros((mdp.n_states, mdp.n_states), dtype=bool)
    live = (mdp.prob > 0) & ~mdp.terminated
    rows = np.broadcast_to(np.arange(mdp.n_states)[:, None, None], live.shape)
    step[rows[live], mdp.next_state[live]] = True
    seen = mdp.start > 0
    frontier = seen.copy()
    while frontier.any():
        frontier = step[frontier].any(axis=0) & ~seen
        seen |= frontier
    return seen & ~mdp.terminal


def check(mdp: TabularMDP, demos: Demos, *, max_episode_steps: int = MAX_EPISODE_STEPS) -> Demos:
    """``demos`` if every step is one ``mdp`` can make (see the module docstring), else
    DemoError naming the first wrong row (counted from 1 in the sorted steps)."""
    n = demos.n_steps
    if n == 0:
        raise DemoError("no steps: a demonstration needs at least one step")
    if n > MAX_SET_STEPS:
        raise DemoError(f"{n:,} steps: a demonstration set holds at most {MAX_SET_STEPS:,}")
    bad = np.flatnonzero(demos.episode < 0)
    if bad.size:  # episodes are numbered 0, 1, …: a negative one is no episode a set holds
        raise DemoError(f"step {bad[0] + 1}: episode {demos.episode[bad[0]]} is negative (episodes count from 0)")
    for name in ("state", "next_state"):
        bad = np.flatnonzero((getattr(demos, name) < 0) | (getattr(demos, name) >= mdp.n_states))
        if bad.size:
            raise DemoError(f"step {bad[0] + 1}: {name} {getattr(demos, name)[bad[0]]} is not a state of {mdp.env_id}")
    bad = np.flatnonzero((demos.action < 0) | (demos.action >= mdp.n_actions))
    if bad.size:
        i = bad[0]
        raise DemoError(f"step {i + 1}: action {demos.action[i]} is out of range 0..{mdp.n_actions - 1}")
    bad = np.flatnonzero(~standing_states(mdp)[demos.state])
    if bad.size:
        raise DemoError(f"step {bad[0] + 1}: {mdp.env_id} can never be in state {demos.state[bad[0]]}")
    s, a = demos.state, demos.action
    match = (mdp.prob[s, a] > 0) & (mdp.next_state[s, a] == demos.next_state[:, None])
    match &= mdp.reward[s, a] == demos.reward[:, None]
    bad = np.flatnonzero(~match.any(axis=1))
    if bad.size:
        i = bad[0]
        raise DemoError(
            f"step {i + 1}: action {a[i]} in state {s[i]} cannot lead to state {demos.next_state[i]} "
            f"with reward {demos.reward[i]:g} in {mdp.env_id}"
        )
    _check_episodes(mdp, demos, match, max_episode_steps)
    return demos


def _check_episodes(mdp: TabularMDP, demos: Demos, match: np.ndarray, max_episode_steps: int) -> None:
    keys = demos.episode_keys()
    first = np.ones(demos.n_steps, dtype=bool)
    first[1:] = keys[1:] != keys[:-1]
    starts = np.flatnonzero(first)
    position = np.arange(demos.n_steps) - starts[keys]
    bad = np.flatnonzero(demos.t != position)
    if bad.size:
        i = bad[0]
        raise DemoError(f"step {i + 1}: t is {demos.t[i]}, expected {position[i]} (each episode counts t from 0, once)")
    if np.any(np.bincount(keys) > max_episode_steps):
        raise DemoError(f"an episode has more than {max_episode_steps:,} steps")
    if keys[-1] + 1 > MAX_EPISODES:
        raise DemoError(f"{keys[-1] + 1:,} episodes: a demonstration set holds at most {MAX_EPISODES:,}")
    bad = np.flatnonzero(first & (mdp.start[demos.state] == 0))
    if bad.size:
        raise DemoError(f"step {bad[0] + 1}: an episode starts in state {demos.state[bad[0]]}, not a start state")
    bad = np.flatnonzero(~first[1:] & (demos.state[1:] != demos.next_state[:-1]))
    if bad.size:
        i = bad[0] + 1
        raise DemoError(f"step {i + 1}: state {demos.state[i]} does not follow the previous step's next_state")
    ended = (match & mdp.terminated[demos.state, demos.action]).any(axis=1)
    bad = np.flatnonzero(ended[:-1] & ~first[1:])
    if bad.size:
        raise DemoError(f"step {bad[0] + 2}: the episode goes on after a step that ended it")


def sample(
    mdp: TabularMDP,
    pi: np.ndarray,
    *,
    episodes: int,
    max_steps: int,
    seed: int,
    demo_id: str = "sampled",
) -> Demos:
    """``episodes`` episodes of policy ``pi`` (float[S, A]) from the start, each cut after
    ``max_steps`` steps, all played at once (one vectorised draw per step)."""
    rng = np.random.default_rng(seed)
    pi_cum = np.cumsum(pi / pi.sum(axis=1, keepdims=True), axis=1)
    pi_cum[:, -1] = 1.0
    out_cum = mdp.prob_cumulative
    state = sample_rows(np.tile(mdp.start_cumulative, (episodes, 1)), rng)
    alive = np.arange(episodes)
    steps = []
    for t in range(max_steps):
        if not alive.size:
            break
        s = state[alive]
        a = sample_rows(pi_cum[s], rng)
        k = sample_rows(out_cum[s, a], rng)
        nxt, done = mdp.next_state[s, a, k], mdp.terminated[s, a, k]
        steps.append((alive, np.full(alive.size, t), s, a, mdp.reward[s, a, k], nxt))
        state[alive] = nxt
        alive = alive[~done]
    cols = [np.concatenate(c) for c in zip(*steps)] if steps else [np.zeros(0, dtype=np.int64)] * 6
    episode, t, s, a, r, nxt = cols
    return Demos.from_table(
        {
            "demo_id": np.full(len(t), demo_id, dtype=object),
            "episode": episode,
            "t": t,
            "state": s,
            "action": a,
            "reward": r,
            "next_state": nxt,
        }
    )
