"""The Play page's pictures: the world as the play grid needs it, the profile likelihood of β,
and reward maps (the true one and one recovered by IRL) with the policy a reward implies."""

from __future__ import annotations

import dataclasses

import numpy as np
import plotly.graph_objects as go

from rlinf.core.mdp import EnvError, TabularMDP
from rlinf.viz import figures, plots

CHI2_HALF = 3.841458820694124 / 2
"""Half the 95% χ²(1) quantile: the drop in log-likelihood that bounds the interval."""


def play_model(mdp: TabularMDP) -> dict:
    """What the play grid steps and draws: shape, cell kinds, starts and P as plain lists."""
    grid = mdp.grid
    if grid is None:
        raise EnvError(f"{mdp.env_id} is not a grid world: it cannot be played here")
    kinds = ["."] * mdp.n_states
    for s in grid.start:
        kinds[s] = "S"
    for s in grid.hazards:
        kinds[s] = "C"
    for s in grid.goals:
        kinds[s] = "G"
    table = [
        [
            [[float(p), int(n), float(r), bool(d)] for p, n, r, d in zip(*(x[s, a] for x in _outcomes(mdp))) if p > 0]
            for a in range(mdp.n_actions)
        ]
        for s in range(mdp.n_states)
    ]
    hazard_rewards = mdp.reward[(mdp.prob > 0) & np.isin(mdp.next_state, grid.start) & (mdp.reward < mdp.reward.max())]
    return {
        "env": mdp.env_id,
        "rows": grid.shape[0],
        "cols": grid.shape[1],
        "kinds": kinds,
        "start": [int(s) for s in grid.start],
        "P": table,
        "hazard": float(hazard_rewards.max()) if grid.hazards and hazard_rewards.size else None,
    }


def _outcomes(mdp: TabularMDP) -> tuple[np.ndarray, ...]:
    return mdp.prob, mdp.next_state, mdp.reward, mdp.terminated


def profile_figure(log_beta: np.ndarray, profile: np.ndarray, beta: float, low: float, high: float) -> go.Figure:
    """ℓ(β) − ℓ(β̂) against β (log axis), the 95% level dashed, the interval shaded."""
    x = np.exp(log_beta)
    y = profile - profile.max()
    keep = y >= -40
    fig = go.Figure(
        [
            go.Scatter(x=x[keep], y=y[keep], mode="lines", name="profile log-likelihood", line=dict(width=2)),
            go.Scatter(
                x=[x[keep][0], x[keep][-1]],
                y=[-CHI2_HALF] * 2,
                mode="lines",
                name="95% level (−1.92)",
                line=dict(dash="dash", width=1),
            ),
            go.Scatter(x=[beta], y=[0.0], mode="markers", name=f"β̂ = {beta:.3g}", marker=dict(size=10)),
        ]
    )
    fig.add_vrect(x0=low, x1=high, fillcolor="rgba(255,75,75,0.12)", line_width=0)
    fig.update_layout(
        height=360,
        margin=dict(l=10, r=10, t=40, b=10),
        title="How rational: log-likelihood of the play against β",
        xaxis=dict(title="β (reward scale of the soft-optimal model)", type="log"),
        yaxis=dict(title="ℓ(β) − ℓ(β̂), nats", range=[-max(8.0, 3 * CHI2_HALF), 0.5]),
        legend=dict(orientation="h", y=-0.25),
    )
    return fig


def reward_figure(
    mdp: TabularMDP, reward: np.ndarray, *, title: str, unit: str, identified: np.ndarray | None = None
) -> go.Figure:
    """A reward for entering each cell as colour, cliff cells included (they are entered); cells
    not ``identified`` (bool[S]: no demonstration entered them) are left blank."""
    if mdp.grid is None:
        shown = np.where(identified, reward, np.nan) if identified is not None else np.asarray(reward)
        return plots.q_table_heatmap(shown[:, None], title=title, action_names=[unit])
    hidden = np.zeros(mdp.n_states, dtype=bool) if identified is None else ~np.asarray(identified, dtype=bool)
    geom = dataclasses.replace(mdp.grid, unreachable=hidden)
    return plots.grid_values(geom, reward, title=title, colorscale="RdBu", text_fmt=".1f", colorbar_title=unit)


def policy_figure(mdp: TabularMDP, q: np.ndarray, *, title: str) -> go.Figure:
    """V of a soft Q (nats, β = 1) as colour and its softmax policy as arrows."""
    pic = figures.agent_picture(mdp, q, np.zeros(mdp.n_states), soft=True, beta=1.0)
    return figures.value_figure(mdp, pic, title=title)
