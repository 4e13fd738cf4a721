"""Dashboard figures from run records: learning curves over seeds and pictures of an agent.

Pure functions (data in, plotly figure out) on top of ``stats`` and ``plots``, so pages only
lay figures out and tests can read every number that is drawn.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import plotly.graph_objects as go

from rlinf.core import stats
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.core.mdp import EnvError, TabularMDP
from rlinf.core.policy import logsumexp, policy_without_exploration
from rlinf.core.rollout import greedy_path
from rlinf.viz import curve_cache, plots, streaming

METRICS = {
    "return": ("returns", "return per episode"),
    "length": ("lengths", "episode length (steps)"),
    "entropy": ("entropy", "policy entropy (nats)"),
}
SMOOTHINGS = ("ema", "window", "none")


@dataclass(frozen=True)
class CurveOptions:
    """How learning curves are summarised and drawn."""

    metric: str = "return"
    x_axis: str = "episodes"
    """"episodes" or "steps" (mean cumulative environment steps over seeds)."""
    smoothing: str = "ema"
    """"ema" (TensorBoard's debiased EMA), "window" (the study's moving window) or "none"."""
    ema_weight: float = 0.9
    window: int = 20
    band: str = "ci95"
    """"std", "sem" or "ci95" across seeds."""
    max_points: int = 300
    """Curves are thinned to this many points so a refresh stays cheap."""
    y_scale: str = "auto"
    """"linear", "symlog" (sign·log10(1+|y|), for returns spanning decades) or "auto" (symlog
    when one run's values reach 30× another's recent level)."""
    recent: int | None = None
    """Draw only the last this many episodes (smoothing still uses all of them); None for all."""


Y_SCALES = ("auto", "linear", "symlog")
EVENT_SYMBOLS = {"beta": "β", "epsilon": "ε", "alpha": "α", "edit": "world edit"}


@dataclass(frozen=True)
class CurveSource:
    """One run on a learning-curve chart: its name, record, colour and change events."""

    name: str
    history: History
    color: str | None = None
    events: tuple[Event, ...] = ()
    key: str | None = None
    """A stable name of the run (its run id): its curves are then extended from
    ``curve_cache.CACHE`` refresh after refresh instead of recomputed. None recomputes them."""


def curve_series(name: str, history: History, opts: CurveOptions, key: str | None = None) -> plots.CurveSeries:
    """Smooth each seed, then summarise across seeds as mean and band, then thin."""
    return _thinned(name, summarise(history, opts, key), opts)


def summarise(history: History, opts: CurveOptions, key: str | None = None) -> curve_cache.Curve:
    """Every episode's x, mean and band; with a ``key``, from the cache (the same numbers)."""
    if key is not None:
        return curve_cache.CACHE.curve(key, history, _cache_spec(opts))
    values = getattr(history, METRICS[opts.metric][0])[:, : history.n].astype(np.float64)
    if opts.smoothing == "ema":
        values = stats.smooth_ema(values, opts.ema_weight)
    elif opts.smoothing == "window":
        values = stats.moving_average(values, max(1, opts.window))
    return curve_cache.Curve(episode_x(history, opts), *stats.band(values, opts.band))


def _cache_spec(opts: CurveOptions) -> curve_cache.Spec:
    param = {"ema": opts.ema_weight, "window": max(1, opts.window)}.get(opts.smoothing)
    smoothing = opts.smoothing if param is not None else "none"
    return curve_cache.Spec(METRICS[opts.metric][0], opts.x_axis, smoothing, param, opts.band)


def _thinned(name: str, curve: curve_cache.Curve, opts: CurveOptions) -> plots.CurveSeries:
    """The drawn part (the last ``opts.recent`` episodes, or all) thinned to ``opts.max_points``."""
    first = max(0, len(curve.x) - opts.recent) if opts.recent else 0
    x, mean, lo, hi = stats.downsample(*(a[first:] for a in curve), max_points=opts.max_points)
    return plots.CurveSeries(name, x, mean, lo, hi)


def episode_x(history: History, opts: CurveOptions) -> np.ndarray:
    """Where each episode sits on the x axis: its index, or the mean cumulative steps."""
    if opts.x_axis == "steps":
        return history.steps().mean(axis=0)
    return np.arange(history.n, dtype=np.float64)


def curves_figure(
    sources: Sequence[CurveSource | tuple[str, History]],
    opts: CurveOptions,
    *,
    title: str = "",
    band_over: str | None = None,
) -> go.Figure:
    """One chart of ``opts.metric`` for several runs, each a mean over its seeds with a band,
    with a thin vertical line where a run's β, ε or α changed or its world was edited.
    ``band_over``: what the band is over when a curve's rows are not all seeds (e.g. "8 seeds × 4 goals")."""
    return go.Figure(curves_spec(sources, opts, title=title, band_over=band_over), _validate=False)


def add_levels(fig: go.Figure, levels: Sequence[tuple[str, float]], x_end: float) -> None:
    """Grey horizontal lines from x = 0 to ``x_end`` at named levels (thresholds), dashed, then dotted."""
    for i, (name, level) in enumerate(levels):
        line = {"color": "grey", "dash": ("dash", "dot", "dashdot")[i % 3]}
        fig.add_trace(go.Scatter(x=[0, x_end], y=[level] * 2, mode="lines", name=name, line=line))


def curves_spec(
    sources: Sequence[CurveSource | tuple[str, History]],
    opts: CurveOptions,
    *,
    title: str = "",
    band_over: str | None = None,
) -> dict:
    """:func:`curves_figure` as a plain ``{"data", "layout"}`` dict."""
    series, kw = _curve_parts(sources, opts, html_text=True)
    if band_over is not None:
        kw["band_label"] = f"{stats.BAND_LABELS[opts.band]} over {band_over}"
    return plots.learning_curve_spec(series, title=title, **kw)


def streaming_spec(
    sources: Sequence[CurveSource | tuple[str, History]], opts: CurveOptions, *, title: str = ""
) -> dict:
    """The same chart as :func:`curves_spec`, for the live view's canvas (rlinf.viz.streaming)."""
    series, kw = _curve_parts(sources, opts, html_text=False)
    kw["symlog_y"] = kw.pop("symlog")
    return streaming.streaming_curve_spec(series, title=title, **kw)


def _curve_parts(sources, opts: CurveOptions, *, html_text: bool) -> tuple[list[plots.CurveSeries], dict]:
    """The thinned series of ``sources`` and the chart's titles, band label, scale and marks
    (their texts HTML-escaped for plotly's hover, plain for a canvas chart)."""
    sources = [s if isinstance(s, CurveSource) else CurveSource(*s) for s in sources]
    drawn = [s for s in sources if s.history.n > 0]
    curves = [summarise(s.history, opts, s.key) for s in drawn]
    series = [replace(_thinned(s.name, c, opts), color=s.color) for s, c in zip(drawn, curves)]
    smooth = {"ema": f"EMA {opts.ema_weight:g}", "window": f"window {opts.window}", "none": "raw"}[opts.smoothing]
    n_seeds = sorted({s.history.n_seeds for s in sources}) or [0]
    seeds = f"{n_seeds[0]}" if len(n_seeds) == 1 else f"{n_seeds[0]}–{n_seeds[-1]}"
    symlog = opts.y_scale == "symlog" or (opts.y_scale == "auto" and wide_span(series))
    longest = max((s.history.n for s in drawn), default=0)
    if opts.recent and opts.recent < longest:
        recent = f", last {opts.recent} episodes"
    else:  # a window as long as the runs shows them whole: say so, not the N typed
        recent = f", all {longest} episodes (fewer than the last {opts.recent} asked)" if opts.recent else ""
    marks = [
        (*m, line.color)
        for s, c, line in zip(drawn, curves, series)
        if (m := _event_marks(s, c.x, line, html_text)) is not None
    ]
    band = "nothing (one seed)" if n_seeds == [1] else f"{stats.BAND_LABELS[opts.band]} over {seeds} seeds"
    return series, dict(
        y_title=f"{METRICS[opts.metric][1]} ({smooth}{', symlog' if symlog else ''})",
        x_title=("environment steps per seed (mean over seeds)" if opts.x_axis == "steps" else "episode") + recent,
        band_label=band + "".join(f" · {a} and {b} coincide (one curve)" for a, b in coinciding(series)),
        symlog=symlog,
        marks=marks,
    )


def coinciding(series: Sequence[plots.CurveSeries]) -> list[tuple[str, str]]:
    """Pairs of curves drawn exactly over each other (e.g. the same Q-learning run by two
    presets): the chart says so, or one would look missing."""
    pairs = []
    for i, a in enumerate(series):
        for b in series[i + 1 :]:
            if (
                a.x.shape == b.x.shape
                and np.array_equal(a.x, b.x)
                and np.allclose(a.mean, b.mean, rtol=0, atol=1e-9, equal_nan=True)
            ):
                pairs.append((a.name, b.name))
    return pairs


def wide_span(series: Sequence[plots.CurveSeries], ratio: float = 30.0) -> bool:
    """True when one curve reaches ``ratio``× the recent level of another (e.g. a wandering soft
    agent at −80,000 beside Q-learning at −13): a linear axis would flatten the smaller one."""
    if len(series) < 2:
        return False
    peaks = [np.nanmax(np.abs(s.mean)) for s in series if np.isfinite(s.mean).any()]
    levels = [np.nanmean(np.abs(s.mean[-max(1, len(s.mean) // 10) :])) for s in series if np.isfinite(s.mean).any()]
    return bool(peaks) and max(peaks) > 100 and max(peaks) > ratio * max(min(levels), 1.0)


def _event_marks(source: CurveSource, x_all: np.ndarray, line: plots.CurveSeries, html_text: bool = True):
    """(x, hover texts) of the run's changes that fall on the drawn part of the chart; ``x_all``
    is every episode's x."""
    events = [e for e in source.events if e.param in EVENT_SYMBOLS and e.episode < source.history.n]
    if not events or line.x.size == 0:
        return None
    xs, texts = [], []
    for e in events:
        x = float(x_all[e.episode])
        if x < line.x[0]:
            continue
        what = "world edited" if e.is_edit else f"{EVENT_SYMBOLS[e.param]} → {float(e.value):g}"
        xs.append(x)
        name = plots.escape(source.name) if html_text else source.name
        texts.append(f"{name}: {what} at episode {e.episode}")
    return (np.array(xs), texts) if xs else None


@dataclass(frozen=True)
class AgentPicture:
    """What the grid pictures of one agent need, in reward units (soft Q divided by β)."""

    q: np.ndarray
    v: np.ndarray
    pi: np.ndarray
    path: list[int]
    visits: np.ndarray


def agent_picture(
    mdp: TabularMDP,
    q: np.ndarray,
    visits: np.ndarray | None = None,
    *,
    soft: bool,
    beta: float,
    ties: str = "split",
) -> AgentPicture:
    """V, π and the greedy path of a Q-table (one seed, or the mean over seeds); a hard agent's
    π breaks ties by ``ties`` (the run's own rule: "first" for the study's code as printed).
    ``visits`` None: an exact solution, which visits nothing."""
    if visits is None:
        visits = np.zeros(mdp.n_states)
    pi = policy_without_exploration(q, soft=soft, ties=ties)
    if soft:
        v = logsumexp(q) / beta
        q = q / beta
    else:
        v = q.max(axis=1)
    v = np.where(mdp.terminal, 0.0, v)
    if mdp.grid is not None:  # cells the agent never stands in stay out of colour scales
        v = np.where(mdp.grid.unreachable, np.nan, v)
        q = np.where(mdp.grid.unreachable[:, None], np.nan, q)
    return AgentPicture(q=q, v=v, pi=pi, path=greedy_path(mdp, q), visits=visits)


def value_figure(
    mdp: TabularMDP,
    pic: AgentPicture,
    *,
    title: str,
    zrange=(None, None),
    numbers: bool = True,
    path: bool = False,
    title_color: str | None = None,
) -> go.Figure:
    """V(s) as colour with its value small in each cell's corner, π(a|s) as arrows from the
    centre (white on dark cells, black on light), optionally the greedy path on top."""
    if mdp.grid is None:
        return plots.q_table_heatmap(pic.q, title=title)
    lo, hi = plots.shared_range(pic.v) if None in zrange else zrange
    traces = plots.value_traces(mdp.grid, pic.v, zmin=lo, zmax=hi, colorbar_title="V", numbers=numbers)
    dark = (np.nan_to_num(pic.v, nan=lo) - lo) / max(hi - lo, 1e-12) <= 0.6
    traces += plots.arrow_traces(mdp.grid, pic.pi, dark=dark)
    if path:
        traces.append(plots.path_trace(mdp.grid, pic.path))
    return plots.grid_figure(mdp.grid, traces, title=title, title_color=title_color)


def q_figure(
    mdp: TabularMDP,
    pic: AgentPicture,
    *,
    title: str,
    zrange=(None, None),
    numbers: bool = False,
    title_color: str | None = None,
) -> go.Figure:
    """The four Q-values of each cell as triangles (a states × actions table off-grid)."""
    if mdp.grid is None:
        return plots.q_table_heatmap(pic.q, title=title)
    return plots.grid_q_triangles(
        mdp.grid, pic.q, title=title, zmin=zrange[0], zmax=zrange[1], numbers=numbers, title_color=title_color
    )


def visits_figure(
    mdp: TabularMDP,
    pic: AgentPicture,
    *,
    title: str,
    zrange=(None, None),
    numbers: bool = True,
    title_color: str | None = None,
) -> go.Figure:
    """Where the agent has been: log10(1 + visits) as colour, the count itself in the cell."""
    counts = pic.visits.astype(np.float64)
    if mdp.grid is None:
        return plots.q_table_heatmap(counts[:, None], title=title, action_names=["visits"])
    traces = plots.value_traces(
        mdp.grid,
        np.log10(1 + counts),
        zmin=zrange[0],
        zmax=zrange[1],
        colorscale="Magma",
        numbers=numbers,
        written=counts,
        colorbar_title="log10(1+n)",
    )
    return plots.grid_figure(mdp.grid, traces, title=title, title_color=title_color)


PICTURE_KINDS = ("v", "q", "visits")
"""V with arrows, Q triangles, state visits: the Train page's grid pictures."""


def picture(kind: str, mdp: TabularMDP, pic: AgentPicture, *, zrange, numbers: bool, path: bool, **how) -> go.Figure:
    """One of :data:`PICTURE_KINDS` of an agent; ``how``: title and title colour."""
    if kind == "v":
        return value_figure(mdp, pic, zrange=zrange, numbers=numbers, path=path, **how)
    if kind == "q":
        return q_figure(mdp, pic, zrange=zrange, numbers=numbers, **how)
    return visits_figure(mdp, pic, zrange=zrange, numbers=numbers, **how)


def picture_range(pictures: Sequence[AgentPicture], kind: str) -> tuple[float, float]:
    """The colour scale of a :data:`PICTURE_KINDS` picture over ``pictures`` (one for its own scale,
    several for a shared one): V's whole range, Q's without its far outliers (they get the
    overflow colour), visits' log10(1 + n)."""
    if kind == "q":
        return plots.robust_range(*[p.q for p in pictures])
    if kind == "visits":
        return plots.shared_range(*[np.log10(1 + p.visits.astype(np.float64)) for p in pictures])
    return shared_range(pictures, "v")


def shared_range(pictures: Sequence[AgentPicture], field: str) -> tuple[float, float]:
    """One colour scale for several agents (hard and soft side by side)."""
    return plots.shared_range(*[getattr(p, field) for p in pictures])


CONTROLS_PX = 110
"""Room under an animated grid for its play/pause buttons and step slider, so the cells stay square."""
TITLE_CHAR_PX = 7.5
"""A title character's width at 13 px (the grid pictures' title font), upper bound for wrapping."""


def episode_animation(mdp: TabularMDP, base: go.Figure, states: Sequence[int], *, title: str) -> go.Figure:
    """The agent's position step by step over a picture, played in the browser (plotly frames)."""
    if mdp.grid is None:
        raise EnvError("watching an agent needs a grid world")
    cols = mdp.grid.shape[1]
    rows, cols_ = np.divmod(np.asarray(states), cols)
    fig = go.Figure(base)
    fig.add_trace(
        go.Scatter(
            x=[cols_[0]],
            y=[rows[0]],
            mode="markers",
            name="agent",
            marker=dict(size=22, color="orange", line=dict(color="black", width=2)),
        )
    )
    agent = len(fig.data) - 1
    # plotly.js blanks a heatmap during an animated transition: frames redraw with no transition
    # and carry the V heatmap (trace 0) beside the agent, so the agent walks over its V picture.
    heat = fig.data[0]
    fig.frames = [
        go.Frame(data=[heat, go.Scatter(x=[c], y=[r])], traces=[0, agent], name=str(t))
        for t, (r, c) in enumerate(zip(rows, cols_))
    ]
    steps = [
        dict(
            method="animate",
            label=str(t),
            args=[[str(t)], dict(mode="immediate", frame=dict(duration=0, redraw=True), transition=dict(duration=0))],
        )
        for t in range(len(states))
    ]
    width = fig.layout.width or plots.grid_figure_width(mdp.grid)
    lines = textwrap.wrap(title, max(20, int(width / TITLE_CHAR_PX))) or [""]
    fig.update_layout(  # the title wrapped to the picture's width, the top margin grown to hold it
        title=dict(
            text="<br>".join(plots.escape(line) for line in lines),
            x=0,
            xanchor="left",
            y=1,
            yref="container",
            yanchor="top",
            pad_t=14,
        ),
        margin_t=fig.layout.margin.t + 17 * len(lines),
        margin_b=fig.layout.margin.b + CONTROLS_PX,  # play, pause and the step slider under the grid
        height=fig.layout.height + 17 * len(lines) + CONTROLS_PX,
        updatemenus=[
            dict(
                type="buttons",
                showactive=False,
                x=0,
                y=-0.12,
                xanchor="left",
                buttons=[
                    dict(
                        label="▶ play",
                        method="animate",
                        args=[
                            None,
                            dict(frame=dict(duration=250, redraw=True), transition=dict(duration=0), fromcurrent=True),
                        ],
                    ),
                    dict(
                        label="pause", method="animate", args=[[None], dict(mode="immediate", frame=dict(duration=0))]
                    ),
                ],
            )
        ],
        sliders=[dict(steps=steps, x=0.12, len=0.88, y=-0.05, currentvalue=dict(prefix="step "))],
    )
    return fig


def beta_figure(
    betas: np.ndarray,
    ys: dict[str, np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    y_title: str,
    title: str,
    hlines: dict[str, float] | None = None,
    log_y: bool = False,
    vline: tuple[float, str] | None = None,
) -> go.Figure:
    """A quantity against β on a log x axis (``plots.lines``), reference levels dashed.

    With ``log_y`` the y axis is logarithmic when every finite value has one sign; negative
    quantities (returns) are then drawn as their magnitude and the axis title says so. Mixed
    signs fall back to a linear axis. ``vline`` = (β, label) marks one β with a dotted line.
    """
    # Points joined in β order, whatever order the grid was typed in (a line through 10, 1, 100
    # would cross itself and pass each β at a height nobody measured).
    order = np.argsort(np.asarray(betas, dtype=np.float64), kind="stable")
    betas = np.asarray(betas, dtype=np.float64)[order]
    ys = {
        k: tuple(np.asarray(p)[order] for p in y) if isinstance(y, tuple) else np.asarray(y)[order]
        for k, y in ys.items()
    }
    values = [np.asarray(y if not isinstance(y, tuple) else np.concatenate(y), dtype=np.float64) for y in ys.values()]
    values.append(np.asarray(list((hlines or {}).values()), dtype=np.float64))
    finite = np.concatenate([v[np.isfinite(v)] for v in values])
    negate = log_y and finite.size > 0 and bool(np.all(finite < 0))
    log_y = log_y and finite.size > 0 and (negate or bool(np.all(finite > 0)))
    if negate:
        ys = {k: (-y[0], -y[2], -y[1]) if isinstance(y, tuple) else -np.asarray(y) for k, y in ys.items()}
        hlines = {k: -v for k, v in (hlines or {}).items()}
        y_title = f"−({y_title})"
    fig = plots.lines(
        betas,
        ys,
        x_title="β (reward scale, log)",
        y_title=y_title + (" (log)" if log_y else ""),
        title=title,
        log_x=True,
        hlines=hlines,
    )
    fig.update_layout(height=420, legend=dict(orientation="h", yanchor="top", y=-0.25, x=0))
    if log_y:
        fig.update_yaxes(type="log")
    if vline is not None and finite.size:
        lo, hi = (np.abs(finite).min(), np.abs(finite).max()) if negate else (finite.min(), finite.max())
        fig.add_trace(
            go.Scatter(
                x=[vline[0], vline[0]],
                y=[lo, hi],
                mode="lines",
                name=vline[1],
                line=dict(color="grey", dash="dot", width=1.5),
            )
        )
    return fig
