"""Episodes played by a fixed policy on the compiled model: to watch an agent and to draw the
greedy path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.mdp import TabularMDP


@dataclass(frozen=True)
class Episode:
    """One played episode: states[t] --actions[t]--> states[t+1], rewards[t]."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool

    @property
    def total_return(self) -> float:
        return float(self.rewards.sum())


def play(mdp: TabularMDP, pi: np.ndarray, *, seed: int = 0, max_steps: int = 500) -> Episode:
    """Sample one episode of policy ``pi`` (float[S, A]) from the start distribution."""
    rng = np.random.default_rng(seed)
    s = int(rng.choice(mdp.n_states, p=mdp.start))
    states, actions, rewards = [s], [], []
    done = False
    for _ in range(max_steps):
        a = int(rng.choice(mdp.n_actions, p=pi[s] / pi[s].sum()))
        k = int(rng.choice(mdp.prob.shape[2], p=mdp.prob[s, a]))
        s, r, done = int(mdp.next_state[s, a, k]), float(mdp.reward[s, a, k]), bool(mdp.terminated[s, a, k])
        states.append(s)
        actions.append(a)
        rewards.append(r)
        if done:
            break
    return Episode(np.array(states), np.array(actions, dtype=np.int64), np.array(rewards), done)


def ending(mdp: TabularMDP, episode: Episode, cap: int) -> str:
    """How an episode ended, read from the state it ended in: an episode that terminates may
    have fallen into a hole, not reached the goal."""
    if not episode.terminated:
        return f"was cut at {cap} steps"
    last = int(episode.states[-1])
    if mdp.grid is not None and last in mdp.grid.goals:
        return "reached the goal"
    if mdp.grid is not None and last in mdp.grid.hazards:
        return f"ended in a hazard at (row, col) {mdp.grid.row_col(last)}"
    return f"ended in terminal state {last}"


def greedy_path(mdp: TabularMDP, q: np.ndarray, *, max_steps: int = 200) -> list[int]:
    """States visited by argmax Q from the most likely start, taking the most likely outcome,
    until termination, a repeated state, or ``max_steps``."""
    s = int(np.argmax(mdp.start))
    path = [s]
    seen = {s}
    for _ in range(max_steps):
        a = int(np.argmax(q[s]))
        k = int(np.argmax(mdp.prob[s, a]))
        done = bool(mdp.terminated[s, a, k])
        s = int(mdp.next_state[s, a, k])
        path.append(s)
        if done or s in seen:
            break
        seen.add(s)
    return path


def sample_rows(cumulative: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of cumulative probabilities ``cumulative[m, K]`` (last column 1): the
    vectorised draw every batch of simulated episodes uses (actions, then outcomes)."""
    u = rng.random(cumulative.shape[0])[:, None]
    return np.minimum((u >= cumulative).sum(axis=1), cumulative.shape[1] - 1)
