"""The deep multi-goal page's pictures (pure: arrays in, plotly figures out): return curves with a
band over seeds and β marks, rollouts over the plane with the four goals (Haarnoja et al. 2017,
Fig. 4.1), and Q(s, ·) at a probe state as contours with the policy's actions on top (the style
of softqlearning's QFPolicyPlotter)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import plotly.graph_objects as go

BOUND = 7.0
GOAL_RADIUS = 1.0
_FONT = dict(size=13)


@dataclass(frozen=True)
class Curve:
    name: str
    steps: np.ndarray
    """int[points]: env steps per seed."""
    returns: np.ndarray
    """float[points, seeds]: mean episode return per seed at each point (NaN: no episode ended)."""
    color: str


def band(returns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, low, high) over seeds at each point, ignoring seeds without an episode there."""
    with warnings.catch_warnings():  # a point where no seed finished an episode is NaN, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(returns, axis=1), np.nanmin(returns, axis=1), np.nanmax(returns, axis=1)


def return_curves(
    curves: Sequence[Curve], marks: Sequence[tuple[float, str]], *, width: int | None = None, height: int = 360
) -> go.Figure:
    """Each learner's mean episode return over its seeds, the band from the lowest seed to the
    highest, and a dotted vertical line with its label at each ``marks`` (step, label)."""
    data: list[dict] = []
    for c in curves:
        mean, lo, hi = band(c.returns)
        x = np.asarray(c.steps, dtype=float)
        data.append(dict(type="scatter", x=np.concatenate([x, x[::-1]]), y=np.concatenate([hi, lo[::-1]]),
                         fill="toself", fillcolor=_rgba(c.color, 0.18), line=dict(width=0), hoverinfo="skip",
                         showlegend=False, name=f"{c.name} band"))  # fmt: skip
        data.append(dict(type="scatter", mode="lines", x=x, y=mean, name=c.name, line=dict(color=c.color, width=2)))
    layout = dict(
        title=dict(text="Return per episode (band: lowest to highest seed)", font=_FONT),
        xaxis=dict(title="env steps per seed"), yaxis=dict(title="mean return over seeds"), height=height,
        margin=dict(l=60, r=15, t=40, b=75), legend=dict(orientation="h", y=-0.32, font=dict(size=11)),
        shapes=[], annotations=[],
    )  # fmt: skip
    if width is not None:
        layout["width"] = width
    for step, label in marks:
        layout["shapes"].append(dict(type="line", x0=step, x1=step, y0=0, y1=1, yref="paper",
                                     line=dict(color="#555", width=1, dash="dot")))  # fmt: skip
        layout["annotations"].append(dict(x=step, y=1, yref="paper", text=label, showarrow=False,
                                          xanchor="left", yanchor="top", font=dict(size=11, color="#333")))  # fmt: skip
    return go.Figure(dict(data=data, layout=layout))


def rollouts_figure(
    title: str, paths: np.ndarray, goals: np.ndarray, goal_xy: np.ndarray, colors: Sequence[str], *, size: int = 400
) -> go.Figure:
    """Rollouts from the start over [−7, 7]²: ``paths`` float[seeds, n, steps + 1, 2], one colour
    per seed; the goals as discs of radius 1 labelled with the rollouts that ended there."""
    data: list[dict] = []
    for s in range(paths.shape[0]):
        xy = np.concatenate([paths[s], np.full((paths.shape[1], 1, 2), np.nan)], axis=1).reshape(-1, 2)
        data.append(dict(type="scatter", mode="lines", x=xy[:, 0], y=xy[:, 1], name=f"seed {s}", hoverinfo="skip",
                         line=dict(color=colors[s % len(colors)], width=1.2), opacity=0.75))  # fmt: skip
    counts = [str(int(np.sum(goals == g))) if goals.size else "" for g in range(len(goal_xy))]
    data.append(dict(type="scatter", mode="markers+text", x=goal_xy[:, 0], y=goal_xy[:, 1], showlegend=False,
                     text=counts, textposition="middle center", hoverinfo="skip",
                     marker=dict(size=1, color="rgba(0,0,0,0)"), textfont=dict(size=12, color="#222")))  # fmt: skip
    data.append(dict(type="scatter", mode="markers", x=[0.0], y=[0.0], name="start", showlegend=False,
                     marker=dict(symbol="x", size=8, color="black")))  # fmt: skip
    shapes = [dict(type="circle", x0=gx - GOAL_RADIUS, x1=gx + GOAL_RADIUS, y0=gy - GOAL_RADIUS, y1=gy + GOAL_RADIUS,
                   line=dict(color="#2a7", width=1.5), fillcolor="rgba(40,170,120,0.15)")
              for gx, gy in goal_xy]  # fmt: skip
    axis = dict(range=[-BOUND, BOUND], zeroline=False, constrain="domain")
    layout = dict(
        title=dict(text=title, font=_FONT), width=size, height=size + 30, shapes=shapes, showlegend=False,
        xaxis={**axis, "title": "x"}, yaxis={**axis, "title": "y", "scaleanchor": "x", "scaleratio": 1},
        margin=dict(l=50, r=10, t=40, b=45),
    )  # fmt: skip
    return go.Figure(dict(data=data, layout=layout))


def q_contour(title: str, q: np.ndarray, action_grid: np.ndarray, samples: np.ndarray, *, size: int = 400) -> go.Figure:
    """Q(s, a) over the action square as filled contours (``q`` float[a_y, a_x] on ``action_grid``
    along each axis) with the policy's actions at s as dots (QFPolicyPlotter's picture)."""
    data = [
        dict(
            type="contour",
            x=action_grid,
            y=action_grid,
            z=q,
            colorscale="Viridis",
            ncontours=20,
            colorbar=dict(title=dict(text="Q"), thickness=12),
            hovertemplate="a=(%{x:.2f}, %{y:.2f})<br>Q=%{z:.1f}<extra></extra>",
        ),  # fmt: skip
        dict(
            type="scatter",
            mode="markers",
            x=samples[:, 0],
            y=samples[:, 1],
            name="π(·|s)",
            marker=dict(color="#e33", size=6, line=dict(color="white", width=0.5)),
            hoverinfo="skip",
        ),  # fmt: skip
    ]
    axis = dict(range=[-1, 1], zeroline=False, constrain="domain")
    layout = dict(
        title=dict(text=title, font=_FONT), width=size + 40, height=size + 30, showlegend=False,
        xaxis={**axis, "title": "action x"}, yaxis={**axis, "title": "action y", "scaleanchor": "x", "scaleratio": 1},
        margin=dict(l=50, r=10, t=40, b=45),
    )  # fmt: skip
    return go.Figure(dict(data=data, layout=layout))


def _rgba(color: str, alpha: float) -> str:
    """``#rrggbb`` as an rgba() string with ``alpha``; any other colour as it is."""
    if color.startswith("#") and len(color) == 7:
        r, g, b = (int(color[i : i + 2], 16) for i in (1, 3, 5))
        return f"rgba({r},{g},{b},{alpha})"
    return color
