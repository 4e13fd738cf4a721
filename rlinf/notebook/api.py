"""Three lines in a notebook: ``r = rlinf.train(algo="soft", beta=10, seeds=5)``, ``r.episodes``
(a pandas DataFrame with the episodes CSV's columns), ``r.plot()`` (the dashboard's curves
figure); ``rlinf.solve(...)`` gives the exact solution to check a learner against. Thin on
purpose: the one training loop (rlinf.core.training), the one figure builder (rlinf.viz)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from rlinf.core.columns import EPISODE_COLUMNS, Q_COLUMNS
from rlinf.core.config import TrainConfig
from rlinf.core.exact import Evaluation, Solution, evaluate
from rlinf.core.exact import solve as solve_exactly
from rlinf.core.labels import default_label
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.training import TrainingRun
from rlinf.core.training import train as train_run

if TYPE_CHECKING:
    import pandas as pd
    import plotly.graph_objects as go


@dataclass
class Trained:
    """A finished training: its config, its episodes and Q-tables as DataFrames, its curves."""

    run: TrainingRun

    @property
    def config(self) -> TrainConfig:
        return self.run.config

    @property
    def episodes(self) -> pd.DataFrame:
        """One row per (seed, episode), the episodes CSV's columns in its order."""
        return _frame(self.run.episode_table(), EPISODE_COLUMNS)

    @property
    def q(self) -> pd.DataFrame:
        """One row per (seed, state, action), the Q-table CSV's columns (soft Q β-scaled)."""
        return _frame(self.run.q_table(), Q_COLUMNS)

    def plot(self, metric: str = "return", **options) -> go.Figure:
        """The dashboard's curves chart of ``metric`` ("return", "length" or "entropy"): the mean
        over seeds with a band; ``options`` are rlinf.viz.figures.CurveOptions' fields."""
        from rlinf.viz import figures

        opts = figures.CurveOptions(metric=metric, **options)
        label = default_label(self.config)
        return figures.curves_figure([(label, self.run.history)], opts, title=f"{label}: {metric}")


@dataclass
class Solved:
    """An exact solution on its world: V, Q and the policy, and what that policy achieves."""

    solution: Solution
    mdp: TabularMDP

    @property
    def v_start(self) -> float:
        """V(start): reward units for "hard", β-scaled for "soft" and "posterior"."""
        return self.solution.v_start(self.mdp)

    @property
    def policy(self) -> np.ndarray:
        """π(a|s), one row per state."""
        return self.solution.pi

    def evaluate(self) -> Evaluation:
        """The policy's exact expected return and length from the start (None if it may never end)."""
        return evaluate(self.mdp, self.solution.pi)


def train(algo: str = "q", **config) -> Trained:
    """Train ``TrainConfig(algo=algo, **config)`` to the end (every seed, every core); bad values
    raise ConfigError with one line saying which."""
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise TypeError(f"unknown TrainConfig field(s) {unknown}: use {sorted(known)}")
    return Trained(train_run(TrainConfig(algo=algo, **config)))


def solve(
    env: str = "CliffWalking-v1",
    method: str = "hard",
    *,
    beta: float = 1.0,
    gamma: float = 0.95,
    as_printed: bool = False,
) -> Solved:
    """Value iteration ("hard"), soft value iteration ("soft") or the exact posterior
    ("posterior") on ``env``, to the fixed point."""
    mdp = compile_env(env)
    return Solved(solve_exactly(mdp, method, beta=beta, gamma=gamma, as_printed=as_printed), mdp)


def _frame(table: dict[str, np.ndarray], columns: tuple[str, ...]) -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame({c: table[c] for c in columns}, columns=list(columns))
