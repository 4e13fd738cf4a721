"""Figures of the robustness study: a measure against the perturbation strength p, one line per agent."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go

from rlinf.core import stats
from rlinf.study.robustness import RobustResult
from rlinf.viz import plots

TITLES = {
    "expected_return": "discounted return E[Σ γᵗ r]",
    "regret": "regret (optimum − discounted return)",
    "capped_return": "undiscounted return, episode cut at the cap",
    "capped_regret": "regret (capped optimum − capped return)",
    "occupancy_entropy": "occupancy entropy (nats)",
    "visited_fraction": "share of cells visited",
    "cliff_distance": "mean distance from the cliff (cells)",
}
"""What each plotted measure is, as its axis says it."""
OPTIMUM_OF = {"expected_return": "optimum", "capped_return": "capped_optimum"}
KIND_WORDS = {"slip": "slip probability p", "wind": "wind probability p", "start": "moved-start probability p"}


def robust_figure(
    result: RobustResult, kind: str, measure: str, agents: Sequence[str], *, band: str = "ci95"
) -> go.Figure:
    """``measure`` against p on perturbation ``kind``: mean over seeds with a ``band`` per agent,
    and for a return the perturbed world's optimum (value iteration) as its own line."""
    ps = np.asarray(result.config.ps)
    ys = {}
    for name in agents:
        values = result.metric(name, kind, measure)
        ys[name] = stats.band(values, band) if values.shape[0] > 1 else values.mean(axis=0)
    if measure in OPTIMUM_OF:
        ys["optimum (value iteration)"] = result.metric(agents[0], kind, OPTIMUM_OF[measure])[0]
    seeds = result.config.all_seeds
    name = TITLES[measure].split(" (")[0].capitalize()
    fig = plots.lines(
        ps,
        ys,
        x_title=KIND_WORDS[kind],
        y_title=TITLES[measure],
        title=f"{name} on {kind}, mean, {stats.BAND_LABELS[band]} over {seeds} seeds",
    )
    fig.update_layout(height=440, legend=dict(orientation="h", yanchor="top", y=-0.2, x=0))
    return fig
