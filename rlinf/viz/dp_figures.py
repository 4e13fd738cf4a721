"""Figures of the solvers sweep by sweep: V and π of one sweep on the grid, the cells that
changed most, the convergence curves, a learner's gap to every sweep and to each fixed point over
its episodes.

Pure functions (arrays in, plotly figure out) on top of :mod:`rlinf.viz.plots`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import plotly.graph_objects as go

from rlinf.core.dp_steps import METHODS
from rlinf.core.mdp import GridGeometry
from rlinf.core.numbers import drawn
from rlinf.viz import plots

METHOD_COLORS = dict(zip(METHODS, plots.PALETTE))
"""One colour per solver in every line chart."""
METHOD_NAMES = {"hard": "hard (value iteration)", "soft": "soft VI (variational)", "posterior": "exact posterior"}
CHANGED_COLOR = "crimson"
"""Outline of the cells that changed most in the sweep shown."""
_LINES_LAYOUT = dict(
    template="none",
    height=320,
    margin=dict(l=60, r=20, t=50, b=45),
    paper_bgcolor="white",
    font=dict(family="sans-serif", size=12, color="#2a3f5f"),
    hovermode="x unified",
)


def sweep_figure(
    geom: GridGeometry,
    v: np.ndarray,
    pi: np.ndarray,
    changed: np.ndarray,
    *,
    title: str,
    zrange: tuple[float, float],
) -> go.Figure:
    """V of one sweep (reward units) with its policy's arrows and the changed cells outlined."""
    fig = plots.grid_values(geom, v, title=title, zmin=zrange[0], zmax=zrange[1], colorbar_title=plots.better("V"))
    plots.grid_policy_arrows(geom, pi, base=fig)
    fig.add_trace(cell_outlines(geom, changed))
    return fig


def cell_outlines(geom: GridGeometry, states: np.ndarray) -> go.Scatter:
    """A square just inside each of ``states``, one line trace (NaN between squares)."""
    r, c = np.divmod(np.asarray(states, dtype=np.int64), geom.shape[1])
    h, gap = 0.45, np.full(len(r), np.nan)
    xs = np.column_stack([c - h, c + h, c + h, c - h, c - h, gap]).ravel()
    ys = np.column_stack([r - h, r - h, r + h, r + h, r - h, gap]).ravel()
    return go.Scatter(
        x=xs,
        y=ys,
        mode="lines",
        line=dict(color=CHANGED_COLOR, width=2),
        name="changed most",
        showlegend=False,
        hoverinfo="skip",
    )


def value_range(geom: GridGeometry, *values: np.ndarray) -> tuple[float, float]:
    """One colour scale over every array given (all sweeps of a method, say), masked cells left out."""
    return plots.shared_range(*[np.where(geom.unreachable, np.nan, np.asarray(v, dtype=np.float64)) for v in values])


def convergence_figure(residuals: Mapping[str, np.ndarray], *, shown: int, threshold: float) -> go.Figure:
    """max_s |V_k − V_{k−1}| per sweep on a log axis, per method, to the sweeps computed so far."""
    fig = go.Figure()
    for method, res in residuals.items():
        k = np.arange(1, len(res) + 1)
        fig.add_trace(
            go.Scatter(
                x=k,
                y=np.where(res > 0, res, np.nan),
                mode="lines",
                name=METHOD_NAMES.get(method, method),
                line=dict(color=METHOD_COLORS.get(method), width=2),
            )
        )
    fig.add_hline(y=threshold, line=dict(color="grey", dash="dot"), annotation_text=drawn(threshold))
    _mark_sweep(fig, shown)
    fig.update_layout(
        **_LINES_LAYOUT,
        title="Convergence: largest change per sweep (reward units)",
        xaxis_title="sweep k",
        yaxis=dict(type="log", title="max |V_k − V_{k−1}|", exponentformat="power"),
    )
    return fig


def gap_figure(gap: Mapping[str, np.ndarray], *, shown: int) -> go.Figure:
    """‖V_learner − V_k‖∞ against the sweep k, one line per solver."""
    fig = go.Figure()
    for method, g in gap.items():
        fig.add_trace(
            go.Scatter(
                x=np.arange(len(g)),
                y=g,
                mode="lines",
                name=METHOD_NAMES.get(method, method),
                line=dict(color=METHOD_COLORS.get(method), width=2),
            )
        )
    _mark_sweep(fig, shown)
    fig.update_layout(
        **_LINES_LAYOUT,
        title="Gap of the learner to each sweep",
        xaxis_title="sweep k",
        yaxis_title="max_s |V_learner − V_k| (reward units)",
    )
    return fig


def episode_gap_figure(gap: Mapping[str, np.ndarray], episodes: np.ndarray, *, shown: int) -> go.Figure:
    """‖V_learner − V*‖∞ against the episode after which the learner's Q was kept, one line per
    solver (V* its last sweep): the learner approaching each fixed point."""
    fig = go.Figure()
    for method, g in gap.items():
        fig.add_trace(
            go.Scatter(
                x=np.asarray(episodes),
                y=g,
                mode="lines+markers",
                name=METHOD_NAMES.get(method, method),
                line=dict(color=METHOD_COLORS.get(method), width=2),
                marker=dict(size=4),
            )
        )
    _mark_sweep(fig, shown)
    fig.update_layout(
        **_LINES_LAYOUT,
        title="Gap of the learner to each fixed point, over its episodes",
        xaxis_title="episode k",
        yaxis_title="max_s |V_learner,k − V*| (reward units)",
    )
    return fig


def _mark_sweep(fig: go.Figure, shown: int) -> None:
    fig.add_vline(x=shown, line=dict(color="black", width=1))
