"""A stored learner beside the exact sweeps: its V in reward units and its gap to every sweep.

The run store keeps each seed's latest Q-table (the state a run continues from) and a bounded
history of the mean Q over seeds after some episodes (``RunStore.q_history``), so the learner can
be set against every sweep of a solver after episode k, and its approach to a solver's fixed point
read over the episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.config import SOFT_ALGOS
from rlinf.core.dp_steps import Record, live_states
from rlinf.core.mdp import TabularMDP
from rlinf.core.policy import logsumexp, policy_without_exploration
from rlinf.core.training import build_mdp
from rlinf.store.catalog import current_config
from rlinf.store.runstore import RunStore


@dataclass(frozen=True)
class StoredLearner:
    """A run's latest saved Q-tables and the world it learned them in."""

    run_id: str
    algo: str
    beta: float
    """The β in force at the last save (a tweak during the run overrides the config's)."""
    gamma: float
    episodes_done: int
    """Episodes every seed had finished when the Q-tables were saved."""
    mdp: TabularMDP
    mdp_key: str
    """The env id and the world edits in force, a cache key for ``mdp``."""
    q: np.ndarray
    """float[n_seeds, S, A], as learned (soft Q in β-scaled units)."""
    seeds: tuple[int, ...]
    episodes: np.ndarray
    """int64[K]: the episodes after which the mean Q was kept, increasing; the last is ``episodes_done``."""
    q_history: np.ndarray
    """float[K, S, A]: the mean Q over seeds after each of ``episodes``; the last is ``q.mean(axis=0)``."""
    first_beta: float | None = None
    """The config's β, before any tweak (None: ``beta`` throughout)."""
    beta_changes: tuple[tuple[int, float], ...] = ()
    """(episode, β) of each β tweak, in order: that β was in force from that episode on."""
    as_printed: bool = False
    """Trained as the study's appendix code (first-index argmax, no terminal masking, no step cap):
    its Q estimates the solvers run ``as_printed``, and its greedy ties go to the first index."""

    def beta_after(self, episodes_done: int) -> float:
        """The β in force in the last of ``episodes_done`` episodes: a snapshot's Q is in those units."""
        in_force = [b for e, b in self.beta_changes if e < episodes_done]
        return in_force[-1] if in_force else (self.beta if self.first_beta is None else self.first_beta)

    @property
    def soft(self) -> bool:
        return self.algo in SOFT_ALGOS

    @property
    def ties(self) -> str:
        """The tie rule of its greedy policy: "first" (np.argmax) as printed, "split" otherwise."""
        return "first" if self.as_printed else "split"

    @property
    def matching_method(self) -> str:
        """The solver this learner estimates: soft VI for soft Q, value iteration otherwise."""
        return "soft" if self.soft else "hard"

    def picture(self, seed: int | None) -> tuple[np.ndarray, np.ndarray]:
        """(V in reward units, π) of one seed's Q, or of the mean Q over seeds when ``seed`` is None."""
        return self.value(self.q.mean(axis=0) if seed is None else self.q[self.seeds.index(seed)])

    def snapshot(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(V in reward units, π) of the mean Q over seeds after episode ``episodes[i]``, scaled by
        the β in force then (a run tweaked in β learned its earlier Q in the earlier units)."""
        return self.value(self.q_history[i], self.beta_after(int(self.episodes[i])))

    def value(self, q: np.ndarray, beta: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(V in reward units, π) of one Q-table[S, A]: log Σ exp Q / β and softmax for soft Q,
        max and greedy (the run's tie rule) else (``beta``: the last saved one unless given).

        V(terminal) is 0, except as printed: there it is what the run bootstraps from, the
        never-updated row's log Σ exp 0 / β = log|A| / β (soft; max 0 = 0 hard), as the
        as-printed solvers have it."""
        v = logsumexp(q) / (self.beta if beta is None else beta) if self.soft else q.max(axis=1)
        pi = policy_without_exploration(q, soft=self.soft, ties=self.ties)
        return (v if self.as_printed else np.where(self.mdp.terminal, 0.0, v)), pi


def load_learner(store: RunStore, run_id: str) -> StoredLearner | None:
    """The run's latest saved Q-tables, or None before its first chunk was saved (or if imported)."""
    state = store.load_state(run_id)
    if state is None:
        return None
    episodes, q_history = store.q_history(run_id)
    latest = state.q.mean(axis=0)
    keep = episodes < state.episodes_done if q_history.shape[1:] == latest.shape else np.zeros(len(episodes), bool)
    # the last snapshot is taken from the state itself, so a run saved without the history has one
    episodes = np.append(episodes[keep], state.episodes_done)
    q_history = np.concatenate([q_history[keep].reshape(-1, *latest.shape), latest[None]])
    config = current_config(store, run_id)
    changes = tuple((e.episode, float(e.value)) for e in store.events(run_id) if e.param == "beta")
    return StoredLearner(
        run_id=run_id,
        algo=config.algo,
        beta=changes[-1][1] if changes else config.beta,
        gamma=config.gamma,
        episodes_done=state.episodes_done,
        mdp=build_mdp(config),
        mdp_key=f"{config.env} {config.edits!r}",
        q=state.q,
        seeds=tuple(config.seed_list),
        episodes=episodes,
        q_history=q_history,
        first_beta=config.beta,
        beta_changes=changes,
        as_printed=config.as_printed,
    )


def gaps(rec: Record, v_learner: np.ndarray, mdp: TabularMDP) -> np.ndarray:
    """float[K+1]: ‖V_learner − V_k‖∞ over the :func:`live_states`, for each sweep k (reward units)."""
    keep = live_states(mdp)
    return np.max(np.abs(rec.v[:, keep] - np.asarray(v_learner)[keep]), axis=1)


def episode_gaps(learner: StoredLearner, rec: Record) -> np.ndarray:
    """float[K]: ‖V_learner − V*‖∞ over the :func:`live_states` for each kept snapshot, V* the
    solver's last sweep (its fixed point once converged), in reward units: the learner's approach."""
    keep = live_states(learner.mdp)
    v = np.array([learner.snapshot(i)[0] for i in range(len(learner.episodes))]).reshape(len(learner.episodes), -1)
    return np.max(np.abs(v[:, keep] - rec.v[-1][keep]), axis=1, initial=0.0)
