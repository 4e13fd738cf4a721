"""Headless training: a config in, a finished run out, chunk by chunk with a callback.

The callback is rlinf.core.progress's ``on_progress(episodes_done, episodes)``; False stops.
The dashboard's RunManager drives the same ``Run`` object from a background thread.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper
from rlinf.core.blocks import train_blocks
from rlinf.core.cancel import finished
from rlinf.core.columns import EPISODE_COLUMNS, Q_COLUMNS
from rlinf.core.config import TrainConfig
from rlinf.core.envs import make_edited_env
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.policy import policy_without_exploration
from rlinf.core.progress import Progress, go_on


def build_mdp(config: TrainConfig) -> TabularMDP:
    """The compiled model a config trains on (its edits applied, and named on its grid so every
    picture marks the edited cells)."""
    mdp = compile_env(make_edited_env(config.env, config.edits))
    if mdp.grid is None or not config.edits:
        return mdp
    last = {e.state: e.said() for e in config.edits}  # a cell edited twice is what it became last
    return replace(mdp, grid=replace(mdp.grid, edited=tuple(last.items())))


def hyper_of(config: TrainConfig, mdp: TabularMDP) -> Hyper:
    return Hyper(
        algo=config.algo,
        alpha=config.alpha,
        gamma=config.gamma,
        beta=config.beta,
        eps_start=config.eps_start,
        eps_end=config.eps_end,
        eps_decay=config.eps_decay,
        max_steps=config.resolved_max_steps(mdp.max_episode_steps),
        as_printed=config.as_printed,
    )


@dataclass
class TrainingRun:
    """One configuration trained over its seeds: model, learner state and record."""

    config: TrainConfig
    run_id: str
    mdp: TabularMDP
    hyper: Hyper
    state: AgentState
    history: History
    world_rev: int = 0
    events: list[Event] = field(default_factory=list)
    """Parameter changes and grid edits, in episode order."""

    @classmethod
    def start(cls, config: TrainConfig, run_id: str | None = None) -> TrainingRun:
        config.validate()
        mdp = build_mdp(config)
        return cls(
            config=config,
            run_id=run_id or config.default_run_id(),
            mdp=mdp,
            hyper=hyper_of(config, mdp),
            state=AgentState.fresh(mdp, config.seed_list),
            history=History(config.seeds, config.episodes),
        )

    @property
    def episodes_done(self) -> int:
        return self.state.episode

    def step(self, n_episodes: int, cancel: np.ndarray | None = None) -> ChunkResult:
        """Train the next ``n_episodes`` episodes of every seed (on every core) and record them;
        Cancelled (nothing recorded) once ``cancel[0]`` is set."""
        chunk = finished(train_blocks(self.mdp, self.state, self.hyper, n_episodes, cancel))
        self.history.append(chunk, self.hyper, self.world_rev)
        return chunk

    def episode_table(self, start: int = 0) -> dict[str, np.ndarray]:
        """The episodes-CSV columns for episodes ``start``.. of every seed."""
        return episode_table(self.run_id, self.config, self.hyper.gamma, self.history, start)

    def q_table(self) -> dict[str, np.ndarray]:
        """The Q-table-CSV columns for every seed's latest Q."""
        return q_table(self.run_id, self.config, self.state.q, self.mdp)


def episode_table(run_id: str, config: TrainConfig, gamma: float, history: History, start: int = 0) -> dict:
    """EPISODE_COLUMNS rows of a history (beta empty for algorithms without one)."""
    rows = history.rows(config.seed_list, start)
    n = len(rows["seed"])
    rows["run_id"] = np.full(n, run_id, dtype=object)
    rows["env"] = np.full(n, config.env, dtype=object)
    rows["algo"] = np.full(n, config.algo, dtype=object)
    rows["gamma"] = np.full(n, gamma)
    if not config.uses_beta:
        rows["beta"] = np.full(n, np.nan)
    return {c: rows[c] for c in EPISODE_COLUMNS}


def q_table(run_id: str, config: TrainConfig, q: np.ndarray, mdp: TabularMDP) -> dict:
    """Per-seed Q and its policy without exploration as Q_COLUMNS rows (row/col -1 off-grid;
    as printed, the hard policy is the first-index argmax)."""
    seeds = config.seed_list
    pi = policy_without_exploration(q, soft=config.uses_beta, ties=config.ties)
    n_seeds, n_s, n_a = q.shape
    state = np.tile(np.repeat(np.arange(n_s), n_a), n_seeds)
    cols = mdp.grid.shape[1] if mdp.grid is not None else 0
    table = {
        "run_id": np.full(state.size, run_id, dtype=object),
        "seed": np.repeat(np.asarray(seeds), n_s * n_a),
        "state": state,
        "row": state // cols if cols else np.full(state.size, -1),
        "col": state % cols if cols else np.full(state.size, -1),
        "action": np.tile(np.arange(n_a), n_seeds * n_s),
        "q": q.ravel(),
        "pi": pi.ravel(),
    }
    return {c: table[c] for c in Q_COLUMNS}


def train(
    config: TrainConfig,
    *,
    run_id: str | None = None,
    chunk_episodes: int = 50,
    on_progress: Progress | None = None,
    start: TrainingRun | None = None,
    cancel: np.ndarray | None = None,
) -> TrainingRun:
    """Train ``config`` to the end, or until ``on_progress(episodes_done, episodes)`` (after each
    chunk) returns False; Cancelled once ``cancel[0]`` is set. ``start``: a run of ``config``
    built by the caller (e.g. before anything is stored), else a fresh one."""
    run = start if start is not None else TrainingRun.start(config, run_id)
    while run.episodes_done < config.episodes:
        run.step(min(chunk_episodes, config.episodes - run.episodes_done), cancel)
        if not go_on(on_progress, run.episodes_done, config.episodes):
            break
    return run
