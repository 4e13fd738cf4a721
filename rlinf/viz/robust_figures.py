"""Figures of the robustness study: a measure against the perturbation strength p, one line per agent."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import plotly.graph_objects as go

from rlinf.core import stats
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
KIND_WORDS = {"slip": "slip probability p", "wind": "wind probability p", "start": "moved-start probability p"}


def robust_figure(
    ps: Sequence[float],
    series: Mapping[str, np.ndarray],
    *,
    kind: str,
    measure: str,
    optimum: np.ndarray | None = None,
    band: str = "ci95",
    exact: Sequence[str] = (),
) -> go.Figure:
    """``measure`` against p on perturbation ``kind``: per agent (``series``: float[seeds, ps]) the
    mean over seeds with a ``band``, and the perturbed world's ``optimum`` as its own line. Agents in
    ``exact`` learned one policy in every seed: their line is that policy's exact value, no band
    (a band over identical seeds would pretend to be a spread)."""
    ys = {}
    seeds = 0
    for name, values in series.items():
        values = np.asarray(values, dtype=np.float64)
        seeds = values.shape[0]
        ys[name] = stats.band(values, band) if seeds > 1 and name not in exact else values.mean(axis=0)
    if optimum is not None:
        ys["optimum (exact)"] = np.asarray(optimum, dtype=np.float64)
    name = TITLES[measure].split(" (")[0].capitalize()
    spread = stats.BAND_LABELS[band] if seeds > 1 else "one seed: no band"
    fig = plots.lines(
        np.asarray(ps, dtype=np.float64),
        ys,
        x_title=KIND_WORDS[kind],
        y_title=TITLES[measure],
        title=f"{name} on {kind}, mean, {spread} over {seeds} seeds"
        + (f"; exact, one policy in every seed: {', '.join(e for e in exact if e in series)}" if exact else ""),
    )
    fig.update_layout(height=440, legend=dict(orientation="h", yanchor="top", y=-0.2, x=0))
    return fig
