"""Plotly figure builders: pure functions from arrays to ``go.Figure``, nothing else.

Grid pictures put column ``c`` at x = c and row ``r`` at y = r on a reversed y axis, so row 0
is on top and every cell centre is an integer point. Each logical layer (values, labels,
arrows, path) is one trace whatever the grid size; line layers separate their segments with
NaN, which plotly draws as gaps and which keeps the arrays numeric.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import plotly.graph_objects as go
from plotly.colors import qualitative, sample_colorscale

from rlinf.core.mdp import GridGeometry
from rlinf.core.numbers import minus

PALETTE = qualitative.Plotly
"""Colours given, in order, to series that do not choose their own."""
RUN_COLORS = list(dict.fromkeys(c.upper() for c in qualitative.Plotly + qualitative.Dark24 + qualitative.Light24))
"""Plotly's ten, then 48 more of plotly's qualitative colours: :func:`run_color`."""


def run_color(i: int) -> str:
    """The ``i``-th run's colour, different from every other index's: :data:`RUN_COLORS`, then
    hues a golden angle apart at alternating lightness (runs beyond 58 on one screen)."""
    if i < len(RUN_COLORS):
        return RUN_COLORS[i]
    k = i - len(RUN_COLORS)
    return f"hsl({(k * 137.508) % 360:.1f}, 65%, {(40, 55, 30)[k % 3]}%)"


EDIT_COLOR = "#ff7f0e"
"""Outline of a cell a user edited (world edits), in every grid picture."""
MASK_COLOR = "#c8c8c8"
"""Grey behind masked (unreachable) cells: heatmaps leave NaN cells transparent."""
BOARD_COLOR = "#34495e"
"""Flat colour of reachable cells when arrows or a path are drawn without a base figure."""
Q_LEVELS = 24
"""Colour levels of :func:`grid_q_triangles` (one polygon trace each)."""
OVERFLOW_COLOR = "#d62728"
"""A Q below its picture's colour scale (red: not a Viridis colour)."""
MIN_ARROW_PROB = 0.01
"""Actions less likely than this get no arrow: a head on a zero-length shaft is noise."""
ARROW_LENGTH = 0.36
"""Length, in cells, of the arrow of an action taken with probability 1."""
CELL_PX = (45, 60)
"""Smallest and largest cell side in pixels: a 12-column cliff gets 60 px cells."""
GRID_WIDTH_PX = 720
"""Target width of a grid's cells (a wider grid gets smaller cells, never below the minimum)."""

_MARGIN = dict(l=50, r=20, t=50, b=40)
_LAYOUT = dict(
    template="none",
    margin=_MARGIN,
    paper_bgcolor="white",
    font=dict(family="sans-serif", size=12, color="#2a3f5f"),
)
"""A light look without plotly's named "plotly_white" template, whose validation was most of a
dashboard refresh's server time (``python -m bench.refresh`` prints a refresh's cost)."""
_PLAIN_TICKS = dict(separatethousands=True, exponentformat="none")
"""Linear axes write 100000 as "100,000" (plotly's default would say "100k" or "1e+5")."""
_GRID_MARGIN = dict(l=28, r=96, t=34, b=22)
"""Grid pictures: room for row ticks on the left, the colour bar on the right."""
_DIRECTION_NAMES = {(-1, 0): "up", (0, 1): "right", (1, 0): "down", (0, -1): "left"}


@dataclass(frozen=True)
class CurveSeries:
    """One learning curve: a mean line and the band around it, on a shared x."""

    name: str
    """Legend entry."""
    x: np.ndarray
    """Episode (or step) of each point."""
    mean: np.ndarray
    """The line."""
    lo: np.ndarray
    """Lower edge of the band."""
    hi: np.ndarray
    """Upper edge of the band."""
    color: str | None = None
    """Any CSS colour; None takes the next palette colour."""


def escape(text: object) -> str:
    """The one way user text reaches plotly: plotly draws ``<a href>``, ``<span style>``, ``<b>``
    and ``<br>`` in titles, names and hover texts as markup, so a label is HTML-escaped here."""
    return html.escape(str(text), quote=False)


def learning_curve(series: list[CurveSeries], **how) -> go.Figure:
    """:func:`learning_curve_spec` as a figure (wrapped without plotly's validation)."""
    return go.Figure(learning_curve_spec(series, **how), _validate=False)


def learning_curve_spec(
    series: list[CurveSeries],
    *,
    y_title: str,
    x_title: str,
    band_label: str,
    title: str = "",
    symlog: bool = False,
    marks: Sequence[tuple[np.ndarray, Sequence[str], str | None]] = (),
) -> dict:
    """Mean curves with translucent bands, the band's kind named above the legend, the legend
    in one row under the chart (it never takes the chart's width). Names are shown as plain
    text (HTML escaped). ``symlog`` draws y as sign·log10(1+|y|) with ticks in the data's units.
    ``marks``: (x, hover texts, colour) of thin vertical lines (e.g. where a run was tweaked).

    A plain ``{"data", "layout"}`` dict: a live chart is rebuilt every second for every viewer,
    and even an unvalidated ``go.Figure`` costs more to build than the data."""
    data: list[dict] = []
    for i, s in enumerate(series):
        color = s.color or PALETTE[i % len(PALETTE)]
        name = escape(s.name)
        mean = np.asarray(s.mean, dtype=np.float64)
        data.append(_band(name, s.x, _y(s.lo, symlog), _y(s.hi, symlog), color))
        data.append(
            dict(
                type="scatter",
                x=np.asarray(s.x),
                y=_y(mean, symlog),
                name=name,
                customdata=mean,
                hovertemplate="%{customdata:.4g}",
                mode="lines",
                line=dict(color=color, width=2),
                legendgroup=name,
            )
        )
    data += [_vertical_marks(data, x, texts, color) for x, texts, color in marks]
    layout = dict(
        _LAYOUT,
        height=360,
        title=dict(text=escape(title)),
        hovermode="x unified",
        showlegend=True,
        margin=dict(_MARGIN, b=10),
        legend=dict(
            title=dict(text=escape(f"shaded: {band_label}"), side="top"),
            orientation="h",
            x=0,
            xanchor="left",
            y=-0.25,  # below the axis title, not across it
            yanchor="top",
        ),
        xaxis=dict(title=dict(text=x_title), **_PLAIN_TICKS),
        yaxis=dict(
            title=dict(text=y_title),
            **(_symlog_ticks(series) if symlog else _PLAIN_TICKS),
            **({"range": fitted} if (fitted := fitted_range(series, symlog)) else {}),
        ),
    )
    return dict(data=data, layout=layout)


def _vertical_marks(data: list[dict], x: np.ndarray, texts: Sequence[str], color: str | None) -> dict:
    """Thin dotted vertical lines at ``x`` across the y span of ``data``'s traces, the hover
    text on a marker at the top (one trace, NaN-separated)."""
    ys = [np.asarray(t["y"], dtype=np.float64) for t in data if t.get("y") is not None and len(t["y"])]
    finite = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.zeros(0)
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    x = np.asarray(x, dtype=np.float64)
    gap = np.full(len(x), np.nan)
    return dict(
        type="scatter",
        x=np.column_stack([x, x, gap]).ravel(),
        y=np.tile([lo, hi, np.nan], len(x)),
        mode="lines+markers",
        line=dict(color=color or "grey", width=1, dash="dot"),
        marker=dict(size=np.tile([0, 9, 0], len(x)), symbol="triangle-down", color=color or "grey"),
        text=np.repeat(np.asarray(texts, dtype=object), 3),
        hovertemplate="%{text}<extra></extra>",
        showlegend=False,
        name="changes",
    )


def symlog(y: np.ndarray) -> np.ndarray:
    """sign(y)·log10(1 + |y|): a log axis for values of either sign, linear near 0."""
    y = np.asarray(y, dtype=np.float64)
    return np.sign(y) * np.log10(1.0 + np.abs(y))


def _y(y: np.ndarray, use_symlog: bool) -> np.ndarray:
    y = np.asarray(y, dtype=np.float64)
    return symlog(y) if use_symlog else y


def _symlog_ticks(series: Sequence[CurveSeries]) -> dict:
    """Ticks at 0, ±1, ±10, ±100, … in the data's units over the span of the curves."""
    values = np.concatenate([np.asarray(v, dtype=np.float64) for s in series for v in (s.lo, s.hi)] or [np.zeros(1)])
    values = values[np.isfinite(values)]
    top = int(np.ceil(np.log10(1 + np.abs(values).max()))) if values.size else 1
    mags = [0.0] + [10.0**k for k in range(0, top + 1)]
    ticks = sorted({m * sign + 0.0 for m in mags for sign in (-1, 1)})  # + 0.0: no "-0"
    lo, hi = (symlog(values.min()), symlog(values.max())) if values.size else (0.0, 1.0)
    ticks = [t for t in ticks if lo - 0.5 <= symlog(t) <= hi + 0.5]  # the data's span, half a decade more
    return dict(tickvals=symlog(np.array(ticks)), ticktext=[tick_text(t) for t in ticks])


def tick_text(value: float) -> str:
    """An axis number as every chart writes it: thousands separated, never an exponent, the
    minus plotly's own ticks use ("−100,000", not "-1e+05"); the live canvas charts write theirs
    alike (stream_chart.js)."""
    text = f"{value:,.0f}" if abs(value) >= 1000 or value == round(value) else f"{value:,.4g}"
    return minus(text)


BAND_QUANTILE = 0.05
"""The y axis takes in a band up to this quantile of its low and high edges over the chart: the
mean lines always show whole, a band's first wild episodes (a 95% CI over 5 seeds at episode
0 spans ±10,000 on the cliff) do not stretch the axis."""


def fitted_range(series: Sequence[CurveSeries], use_symlog: bool = False) -> list[float] | None:
    """The y range of a learning-curve chart in drawn units: every mean point, the bands within
    their :data:`BAND_QUANTILE` tails, 4% of margin. None when nothing is finite (plotly's own)."""
    means = [_y(s.mean, use_symlog) for s in series]
    lows = [_y(s.lo, use_symlog) for s in series]
    highs = [_y(s.hi, use_symlog) for s in series]
    points = [v[np.isfinite(v)] for v in means]
    points += [np.atleast_1d(np.nanquantile(v, BAND_QUANTILE)) for v in lows if np.isfinite(v).any()]
    points += [np.atleast_1d(np.nanquantile(v, 1 - BAND_QUANTILE)) for v in highs if np.isfinite(v).any()]
    finite = np.concatenate(points) if points else np.zeros(0)
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    pad = 0.04 * (hi - lo) if hi > lo else max(abs(lo) * 0.1, 0.5)
    return [lo - pad, hi + pad]


def lines(
    x: np.ndarray,
    ys: Mapping[str, np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    x_title: str,
    y_title: str,
    title: str,
    log_x: bool = False,
    hlines: Mapping[str, float] | None = None,
) -> go.Figure:
    """A quantity against a swept parameter (e.g. beta), with dashed reference levels.

    Each ``ys`` value is a line, or ``(mean, lo, hi)`` for a line with a band.
    """
    x = np.asarray(x, dtype=np.float64)
    fig = go.Figure()
    for i, (name, y) in enumerate(ys.items()):
        color, name = PALETTE[i % len(PALETTE)], escape(name)
        if isinstance(y, tuple):
            mean, lo, hi = y
            fig.add_trace(_band(name, x, lo, hi, color))
        else:
            mean = y
        fig.add_trace(
            go.Scatter(
                x=x,
                y=np.asarray(mean, dtype=np.float64),
                name=name,
                mode="lines+markers",
                line=dict(color=color, width=2),
                marker=dict(size=6),
                legendgroup=name,
            )
        )
    span = np.array([np.nanmin(x), np.nanmax(x)]) if x.size else np.zeros(2)
    if span[0] == span[1]:  # one point: a zero-width level would not be drawn, so widen it
        span = span * [0.5, 2.0] if log_x and span[0] > 0 else span + [-1.0, 1.0]
    for j, (name, level) in enumerate((hlines or {}).items()):
        fig.add_trace(
            go.Scatter(
                x=span,
                y=np.full(2, float(level)),
                name=escape(name),
                mode="lines",
                line=dict(color=PALETTE[(len(ys) + j) % len(PALETTE)], dash="dash", width=1.5),
            )
        )
    fig.update_layout(
        **_LAYOUT,
        height=360,
        title=escape(title),
        showlegend=True,
        xaxis=dict(title=x_title, type="log" if log_x else "linear"),
        yaxis_title=y_title,
    )
    return fig


def bar_histogram(
    labels: Sequence[str], counts_by_group: Mapping[str, np.ndarray], *, title: str, y_title: str
) -> go.Figure:
    """Grouped bars, one group per agent: e.g. which goal each rollout reached."""
    fig = go.Figure()
    for i, (group, counts) in enumerate(counts_by_group.items()):
        fig.add_trace(
            go.Bar(
                x=[escape(label) for label in labels],
                y=np.asarray(counts),
                name=escape(group),
                marker_color=PALETTE[i % len(PALETTE)],
            )
        )
    fig.update_layout(**_LAYOUT, height=340, title=escape(title), barmode="group", showlegend=True, yaxis_title=y_title)
    return fig


def shared_range(*arrays: np.ndarray) -> tuple[float, float]:
    """``(zmin, zmax)`` over the finite entries of all arrays, so two maps share one scale.

    With no finite entry the range is (0, 1); a single value v widens to (v - 0.5, v + 0.5).
    """
    finite = [a[np.isfinite(a)] for a in (np.asarray(a, dtype=np.float64) for a in arrays)]
    finite = [a for a in finite if a.size]
    if not finite:
        return 0.0, 1.0
    lo = float(min(a.min() for a in finite))
    hi = float(max(a.max() for a in finite))
    return (lo - 0.5, hi + 0.5) if lo == hi else (lo, hi)


def q_table_heatmap(q: np.ndarray, *, title: str, action_names: Sequence[str] | None = None) -> go.Figure:
    """A whole Q table (states along x, actions along y) for worlds with no grid, e.g. Taxi."""
    q = np.asarray(q, dtype=np.float64)
    n_s, n_a = q.shape
    names = list(action_names) if action_names is not None else [str(a) for a in range(n_a)]
    fig = go.Figure(
        go.Heatmap(
            z=q.T,
            x=np.arange(n_s),
            y=names,
            colorscale="Viridis",
            colorbar=dict(title=dict(text="Q")),
            hovertemplate="state %{x}<br>action %{y}<br>Q = %{z:.3f}<extra></extra>",
        )
    )
    fig.update_layout(
        **_LAYOUT,
        height=140 + 30 * n_a,
        title=escape(title),
        xaxis=dict(title="state", showgrid=False),
        yaxis=dict(title="action", showgrid=False),
    )
    return fig


def grid_values(
    geom: GridGeometry,
    values: np.ndarray,
    *,
    title: str,
    zmin: float | None = None,
    zmax: float | None = None,
    colorscale: str = "Viridis",
    text_fmt: str | None = ".1f",
    colorbar_title: str = "",
    title_color: str | None = None,
) -> go.Figure:
    """A per-state quantity (e.g. V) as a heatmap, its value written small in each cell's corner.

    ``text_fmt`` None writes no numbers. Cells are :func:`cell_pixels` square at a fixed figure
    size, so a row of the colour bar is a row of the grid and nothing is squeezed.
    """
    traces = value_traces(
        geom,
        values,
        zmin=zmin,
        zmax=zmax,
        colorscale=colorscale,
        numbers=text_fmt is not None,
        colorbar_title=colorbar_title,
    )
    return grid_figure(geom, traces, title=title, title_color=title_color)


def value_traces(
    geom: GridGeometry,
    values: np.ndarray,
    *,
    zmin: float | None = None,
    zmax: float | None = None,
    colorscale: str = "Viridis",
    numbers: bool = True,
    written: np.ndarray | None = None,
    colorbar_title: str = "",
) -> list[dict]:
    """The heatmap of a per-state quantity, its corner numbers (``written``, else the values
    coloured) and the cell marks, as trace dicts."""
    rows, cols = geom.shape
    z = np.asarray(values, dtype=np.float64).copy()
    z[geom.unreachable] = np.nan
    lo, hi = shared_range(z) if zmin is None or zmax is None else (zmin, zmax)
    heat = dict(
        type="heatmap",
        z=z.reshape(rows, cols),
        x=np.arange(cols),
        y=np.arange(rows),
        zmin=lo,
        zmax=hi,
        colorscale=colorscale,
        xgap=1,
        ygap=1,
        colorbar=_colorbar(colorbar_title),
        customdata=np.arange(rows * cols).reshape(rows, cols),
        hovertemplate="state %{customdata}<br>value %{z:.3f}<extra></extra>",
    )
    corner = [_corner_numbers(geom, z, lo, hi, colorscale, written)] if numbers else []
    return [heat, *corner, _cell_labels(geom)]


def grid_figure(geom: GridGeometry, traces: Sequence[dict], *, title: str, title_color: str | None = None) -> go.Figure:
    """Trace dicts on a grid's layout, wrapped without plotly's validation: pictures are redrawn
    for every viewer, and validation was most of their cost."""
    data = [*traces, *edit_marks(geom)]
    return go.Figure(dict(data=data, layout=_grid_layout(geom, title, title_color)), _validate=False)


def compact_number(value: float) -> str:
    """At most five characters, so a number fits a cell's corner beside the arrows: −4.4, −13,
    −100, −2k, −80k, −20M; the minus sign as on every axis (rlinf.core.numbers), never an
    exponent. One rule for every picture: one decimal below 10, whole from 10 on, thousands as k
    (its minus is twice a hyphen's width: "−13.2" would reach the arrows), 0 below 0.05."""
    if not np.isfinite(value):
        return ""
    a = abs(value)
    if a >= 999_500:
        text = f"{value / 1e6:.0f}M"
    elif a >= 999.5:
        text = f"{value / 1000:.0f}k"
    elif a >= 9.95 or value == round(value):
        text = f"{value:.0f}"
    elif a >= 0.05:
        text = f"{value:.1f}"
    else:
        text = "0"
    return minus(text)


def _corner_numbers(
    geom: GridGeometry, z: np.ndarray, lo: float, hi: float, colorscale: str, written: np.ndarray | None = None
) -> dict:
    """One text trace: each reachable cell's value (or ``written``) in its top-left corner, clear
    of arrows."""
    cols = geom.shape[1]
    states = np.flatnonzero(np.isfinite(z))
    shown = z if written is None else np.asarray(written, dtype=np.float64)
    r, c = np.divmod(states, cols)
    return dict(
        type="scatter",
        x=c - 0.46,
        y=r - 0.46,
        mode="text",
        textposition="bottom right",
        text=[compact_number(v) for v in shown[states]],
        textfont=dict(size=9, color=_contrast(z[states], lo, hi, colorscale)),
        showlegend=False,
        hoverinfo="skip",
    )


BETTER = "↑ better"
"""Said on every value picture's colour bar: the one colour rule is that the top of the bar (the
scale's light, yellow end in Viridis) is the better value (docs/reading.md)."""


def better(title: str, note: str = "") -> str:
    """A colour bar's title that says which way is better: "V (↑ better)", "Q (↑ better; red: ...)"."""
    return f"{title} ({BETTER}{'; ' + note if note else ''})"


def _contrast(values: np.ndarray, lo: float, hi: float, colorscale: str) -> list[str]:
    """Black or white, whichever contrasts more with the cell's own colour on ``colorscale``
    (its relative luminance, WCAG's: black on a light cell, white on a dark one, on any scale)."""
    t = np.clip((np.asarray(values, dtype=np.float64) - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    if t.size == 0:
        return []
    rgb = (
        np.array(
            [[int(c) for c in col[col.index("(") + 1 : -1].split(",")[:3]] for col in sample_colorscale(colorscale, t)],
            dtype=np.float64,
        )
        / 255.0
    )
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    luminance = linear @ np.array([0.2126, 0.7152, 0.0722])
    # contrast with black (L + 0.05) / 0.05 against white 1.05 / (L + 0.05): black wins above L ≈ 0.18
    return np.where(luminance > 0.179, "black", "white").tolist()


def grid_q_triangles(
    geom: GridGeometry,
    q: np.ndarray,
    *,
    title: str,
    zmin: float | None = None,
    zmax: float | None = None,
    numbers: bool = False,
    title_color: str | None = None,
) -> go.Figure:
    """Each cell cut by its diagonals into four triangles, each coloured by the Q of the action
    facing it (the ``geom.action_vectors`` entry pointing from the centre to its edge).

    Vector shapes: one filled polygon trace per colour level (``Q_LEVELS`` steps of Viridis over
    ``[zmin, zmax]``), so the trace count does not grow with the grid. A Q below ``zmin`` (the
    cliff's −100 under a scale fitted to the rest: :func:`robust_range`) is drawn in
    ``OVERFLOW_COLOR``, named on the colour bar, never stretched into the scale. Cell borders are
    drawn thicker than the diagonals, so two cells' triangles never read as one diamond."""
    rows, cols = geom.shape
    q = np.asarray(q, dtype=np.float64).copy()
    q[geom.unreachable] = np.nan
    lo, hi = robust_range(q) if zmin is None or zmax is None else (float(zmin), float(zmax))
    s, a = np.nonzero(np.isfinite(q))
    values = q[s, a]
    r, c = np.divmod(s, cols)
    d = geom.action_vectors[a]  # (d_row, d_col): the edge the triangle faces
    side = np.abs(d[:, ::-1])  # along that edge
    mid_r, mid_c = r + 0.5 * d[:, 0], c + 0.5 * d[:, 1]
    corners_r = np.column_stack([r, mid_r - 0.5 * side[:, 0], mid_r + 0.5 * side[:, 0], r])
    corners_c = np.column_stack([c, mid_c - 0.5 * side[:, 1], mid_c + 0.5 * side[:, 1], c])
    level = _q_level(values, lo, hi)
    colors = [*sample_colorscale("Viridis", np.linspace(0, 1, Q_LEVELS)), OVERFLOW_COLOR]
    traces = []
    for k in np.unique(level):
        pick = level == k
        gap = np.full((pick.sum(), 1), np.nan)
        traces.append(
            dict(
                type="scatter",
                x=np.hstack([corners_c[pick], gap]).ravel(),
                y=np.hstack([corners_r[pick], gap]).ravel(),
                mode="lines",
                fill="toself",
                fillcolor=colors[k],
                line=dict(width=0),
                showlegend=False,
                hoverinfo="skip",
            )
        )
    names = _action_names(geom)
    inward = 0.3  # the triangle's centroid is a third of the way to its edge; numbers sit a bit further
    low = values < lo
    traces.append(
        dict(
            type="scatter",
            x=c + inward * d[:, 1],
            y=r + inward * d[:, 0],
            mode="markers",
            marker=dict(
                size=cell_pixels(geom) / 3,
                opacity=0,
                color=np.clip(values, lo, hi),
                cmin=lo,
                cmax=hi,
                colorscale="Viridis",
                showscale=True,
                colorbar=_colorbar(better("Q", f"red: below {compact_number(lo)}" if low.any() else "")),
            ),
            customdata=np.column_stack([s, values]),
            text=[f"{names[i]} ({i})" for i in a],
            hovertemplate="state %{customdata[0]} · %{text}<br>Q = %{customdata[1]:.3f}<extra></extra>",
            showlegend=False,
        )
    )
    if numbers:
        t = (np.clip(values, lo, hi) - lo) / max(hi - lo, 1e-12)
        traces.append(
            dict(
                type="scatter",
                x=c + inward * d[:, 1],
                y=r + inward * d[:, 0],
                mode="text",
                text=[compact_number(v) for v in values],
                textfont=dict(size=8, color=np.where((t > 0.6) & ~low, "black", "white").tolist()),
                showlegend=False,
                hoverinfo="skip",
            )
        )
    traces += [_cell_diagonals(geom), _cell_borders(geom), _cell_labels(geom)]
    return grid_figure(geom, traces, title=title, title_color=title_color)


def _colorbar(title: str) -> dict:
    """A grid picture's colour bar, its title along the bar: a title across would widen the
    right margin and squeeze the cells out of square."""
    return dict(title=dict(text=title, side="right"), thickness=12, len=1, outlinewidth=0)


def _q_level(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The colour level of each value: 0..Q_LEVELS-1 over [lo, hi], Q_LEVELS below ``lo``."""
    t = (np.asarray(values, dtype=np.float64) - lo) / max(hi - lo, 1e-12)
    level = np.clip(np.floor(t * Q_LEVELS), 0, Q_LEVELS - 1).astype(np.int64)
    return np.where(t < 0, Q_LEVELS, level)


def robust_range(*arrays: np.ndarray) -> tuple[float, float]:
    """:func:`shared_range` with its floor raised to Tukey's far-out fence (Q1 − 3·IQR): a few
    actions worth far less than the rest (stepping off the cliff) then get the overflow colour
    instead of flattening every other value into one end of the scale."""
    lo, hi = shared_range(*arrays)
    finite = np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in arrays])
    finite = finite[np.isfinite(finite)]
    if finite.size < 4:
        return lo, hi
    q1, q3 = np.percentile(finite, [25, 75])
    fence = q1 - 3 * (q3 - q1)
    return (float(fence), hi) if q3 > q1 and fence > lo else (lo, hi)


def grid_policy_arrows(
    geom: GridGeometry,
    pi: np.ndarray,
    *,
    base: go.Figure | None = None,
    dark: np.ndarray | None = None,
    name: str = "π(a|s)",
) -> go.Figure:
    """:func:`arrow_traces` added to ``base`` (e.g. a V heatmap), or to a plain board."""
    fig = base if base is not None else _board(geom, name)
    fig.add_traces(arrow_traces(geom, pi, dark=dark, name=name))
    return fig


def arrow_traces(
    geom: GridGeometry, pi: np.ndarray, *, dark: np.ndarray | None = None, name: str = "π(a|s)"
) -> list[dict]:
    """One arrow per likely action from each cell's centre, ``ARROW_LENGTH``·π(a|s) cells long.

    Shafts are line traces and heads ``arrow`` markers (``marker.angle`` in degrees clockwise
    from up), white on dark cells and black on light ones (``dark``: bool[S], all dark if None).
    Arrows stay inside the centre cross of a cell, clear of the corner numbers and marks.
    """
    rows, cols = geom.shape
    pi = np.asarray(pi, dtype=np.float64)
    acts = np.ones(rows * cols, dtype=bool)
    acts[geom.unreachable] = False
    acts[list(geom.goals) + list(geom.hazards)] = False
    dark = np.ones(rows * cols, dtype=bool) if dark is None else np.asarray(dark, dtype=bool)
    names = np.array(_action_names(geom))
    traces = []
    for shade, color in ((True, "white"), (False, "black")):
        s, a = np.nonzero((acts & (dark == shade))[:, None] & (pi >= MIN_ARROW_PROB))
        if s.size == 0:
            continue
        p = pi[s, a]
        r0, c0 = np.divmod(s, cols)
        d_row, d_col = geom.action_vectors[a].T
        r1, c1 = r0 + ARROW_LENGTH * p * d_row, c0 + ARROW_LENGTH * p * d_col
        gap = np.full(len(s), np.nan)
        traces.append(
            dict(
                type="scatter",
                x=np.column_stack([c0, c1, gap]).ravel(),
                y=np.column_stack([r0, r1, gap]).ravel(),
                mode="lines",
                line=dict(color=color, width=2),
                name=name,
                legendgroup=name,
                showlegend=False,
                hoverinfo="skip",
            )
        )
        traces.append(
            dict(
                type="scatter",
                x=c1,
                y=r1,
                mode="markers",
                name=name,
                legendgroup=name,
                showlegend=False,
                marker=dict(
                    symbol="arrow",
                    angle=np.degrees(np.arctan2(d_col, -d_row)),
                    size=5 + 7 * p,
                    color=color,
                    line=dict(width=0),
                ),
                customdata=np.column_stack([s, p]),
                text=names[a],
                hovertemplate="state %{customdata[0]}<br>π(%{text}) = %{customdata[1]:.3f}<extra></extra>",
            )
        )
    return traces


def grid_path(
    geom: GridGeometry,
    states: Sequence[int],
    *,
    base: go.Figure | None = None,
    name: str = "greedy path",
    color: str = "crimson",
) -> go.Figure:
    """A state sequence drawn as a line through cell centres (added to ``base`` if given)."""
    fig = base if base is not None else _board(geom, name)
    fig.add_trace(path_trace(geom, states, name=name, color=color))
    return fig


def path_trace(geom: GridGeometry, states: Sequence[int], *, name: str = "greedy path", color: str = "crimson") -> dict:
    """A state sequence as a line through cell centres, as a trace dict."""
    r, c = np.divmod(np.asarray(states, dtype=np.int64), geom.shape[1])
    return dict(
        type="scatter",
        x=c,
        y=r,
        mode="lines+markers",
        name=name,
        showlegend=False,
        line=dict(color=color, width=3),
        marker=dict(color=color, size=7),
        customdata=np.arange(len(r)),
        hovertemplate="step %{customdata}<extra>" + escape(name) + "</extra>",
    )


def _band(name: str, x, lo, hi, color: str) -> dict:
    """One closed polygon (x then reversed x) over the finite part of a band, as a trace dict."""
    x, lo, hi = (np.asarray(v, dtype=np.float64) for v in (x, lo, hi))
    keep = np.isfinite(x) & np.isfinite(lo) & np.isfinite(hi)
    x, lo, hi = x[keep], lo[keep], hi[keep]
    return dict(
        type="scatter",
        x=np.concatenate([x, x[::-1]]),
        y=np.concatenate([hi, lo[::-1]]),
        fill="toself",
        fillcolor=color,
        opacity=0.2,
        line=dict(width=0),
        mode="lines",
        name=name,
        legendgroup=name,
        showlegend=False,
        hoverinfo="skip",
    )


def _action_names(geom: GridGeometry) -> list[str]:
    """'up'/'right'/'down'/'left' from each action's vector, else 'a<i>'."""
    return [
        _DIRECTION_NAMES.get((int(round(dr)), int(round(dc))), f"a{i}")
        for i, (dr, dc) in enumerate(geom.action_vectors)
    ]


def _cell_labels(geom: GridGeometry) -> dict:
    """One text trace: S, G and ✕ (hazard), centred on masked cells, else in the bottom-right
    corner (the value owns the top-left one)."""
    cols = geom.shape[1]
    marks = [(s, "S") for s in geom.start] + [(s, "G") for s in geom.goals]
    marks += [(s, "✕") for s in geom.hazards]
    states = np.array([s for s, _ in marks], dtype=np.int64)
    r, c = np.divmod(states, cols)
    corner = np.where(geom.unreachable[states], 0.0, 0.3)
    return dict(
        type="scatter",
        x=c + corner,
        y=r + corner,
        mode="text",
        text=[t for _, t in marks],
        textfont=dict(color="white", size=14, weight="bold", shadow="0px 0px 3px black"),
        showlegend=False,
        hoverinfo="skip",
    )


def _cell_diagonals(geom: GridGeometry) -> dict:
    """Both diagonals of every reachable cell, as one thin line trace."""
    r, c = np.divmod(np.flatnonzero(~geom.unreachable), geom.shape[1])
    gap = np.full(len(r), np.nan)
    xs = np.column_stack([c - 0.5, c + 0.5, gap, c - 0.5, c + 0.5, gap]).ravel()
    ys = np.column_stack([r - 0.5, r + 0.5, gap, r + 0.5, r - 0.5, gap]).ravel()
    return dict(
        type="scatter",
        x=xs,
        y=ys,
        mode="lines",
        line=dict(color="rgba(255,255,255,0.6)", width=1),
        showlegend=False,
        hoverinfo="skip",
    )


def _cell_borders(geom: GridGeometry) -> dict:
    """Every cell's outline (the grid's lines), thicker than the diagonals, as one line trace."""
    rows, cols = geom.shape
    xs, ys = [], []
    for c in np.arange(cols + 1) - 0.5:
        xs += [c, c, np.nan]
        ys += [-0.5, rows - 0.5, np.nan]
    for r in np.arange(rows + 1) - 0.5:
        xs += [-0.5, cols - 0.5, np.nan]
        ys += [r, r, np.nan]
    return dict(
        type="scatter",
        x=np.array(xs),
        y=np.array(ys),
        mode="lines",
        line=dict(color="white", width=2),
        showlegend=False,
        hoverinfo="skip",
    )


def edit_marks(geom: GridGeometry) -> list[dict]:
    """A dashed orange outline just inside each cell a user edited (``geom.edited``), the edit
    on hover: every picture of an edited world shows where it differs from the registered one."""
    if not geom.edited:
        return []
    states = np.array([s for s, _ in geom.edited], dtype=np.int64)
    r, c = np.divmod(states, geom.shape[1])
    h, gap = 0.42, np.full(len(r), np.nan)
    return [
        dict(
            type="scatter",
            x=np.column_stack([c - h, c + h, c + h, c - h, c - h, gap]).ravel(),
            y=np.column_stack([r - h, r - h, r + h, r + h, r - h, gap]).ravel(),
            mode="lines",
            line=dict(color=EDIT_COLOR, width=3, dash="dash"),
            name="edited",
            showlegend=False,
            hoverinfo="skip",
        ),
        dict(
            type="scatter",
            x=c,
            y=r + h,
            mode="markers",
            marker=dict(size=10, color=EDIT_COLOR, symbol="square"),
            text=[escape(f"edited: {what}") for _, what in geom.edited],
            hovertemplate="%{text}<extra></extra>",
            showlegend=False,
        ),
    ]


def _board(geom: GridGeometry, title: str) -> go.Figure:
    """A plain grid (reachable cells flat, masked cells grey) to draw arrows or a path on."""
    rows, cols = geom.shape
    z = np.where(geom.unreachable, np.nan, 0.0).reshape(rows, cols)
    heat = dict(
        type="heatmap",
        z=z,
        x=np.arange(cols),
        y=np.arange(rows),
        showscale=False,
        colorscale=[[0, BOARD_COLOR], [1, BOARD_COLOR]],
        hoverinfo="skip",
    )
    return grid_figure(geom, [heat, _cell_labels(geom)], title=title)


def cell_pixels(geom: GridGeometry) -> int:
    """The side of a cell in pixels for this grid (see CELL_PX)."""
    return int(np.clip(GRID_WIDTH_PX // max(geom.shape[1], 1), *CELL_PX))


def grid_figure_width(geom: GridGeometry) -> int:
    """The pixel width of a grid picture (cells, margins and colour bar)."""
    return geom.shape[1] * cell_pixels(geom) + _GRID_MARGIN["l"] + _GRID_MARGIN["r"]


def _grid_layout(geom: GridGeometry, title: str, title_color: str | None = None) -> dict:
    """Row 0 on top, square cells of a fixed size, grey behind masked cells, small ticks."""
    rows, cols = geom.shape
    cell = cell_pixels(geom)
    axis = dict(showgrid=False, zeroline=False, ticks="", fixedrange=True, tickfont=dict(size=9))
    return dict(
        _LAYOUT,
        margin=_GRID_MARGIN,
        title=dict(text=escape(title), font=dict(size=13, color=title_color), x=0, xref="paper"),
        width=grid_figure_width(geom),
        height=rows * cell + _GRID_MARGIN["t"] + _GRID_MARGIN["b"],
        plot_bgcolor=MASK_COLOR,
        showlegend=False,
        xaxis=dict(axis, range=[-0.5, cols - 0.5], tickvals=np.arange(cols)),
        yaxis=dict(axis, range=[rows - 0.5, -0.5], tickvals=np.arange(rows)),
    )
