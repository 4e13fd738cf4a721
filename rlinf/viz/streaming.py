"""Learning curves for the live view's canvas charts (uPlot, in ui/live_figures_assets).

A Plotly chart's refresh costs the browser's main thread several times a canvas chart's,
whatever is switched off (``python -m bench.chromium_floor`` prints both); a canvas chart made
for streaming redraws a few thousand points cheaply. This is the same chart as
:func:`rlinf.viz.plots.learning_curve_spec` (mean lines, bands, the symlog axis and its ticks,
the dotted change marks) as plain data: one shared x (the union of the runs' x, None where a run
has no point of its own: the chart joins a run's own points across them, and draws nothing past
a run's last point), per run a mean, low and high array. Pure: numpy in, JSON-ready dict out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rlinf.viz.plots import PALETTE, CurveSeries, _symlog_ticks, fitted_range, symlog


def streaming_curve_spec(
    series: Sequence[CurveSeries],
    *,
    y_title: str,
    x_title: str,
    band_label: str,
    title: str = "",
    symlog_y: bool = False,
    marks: Sequence[tuple[np.ndarray, Sequence[str], str | None]] = (),
) -> dict:
    """What the canvas chart draws; ``marks`` as for ``learning_curve_spec``. Names stay plain
    text (the frame sets them as textContent)."""
    xs = [np.asarray(s.x, dtype=np.float64) for s in series]
    x = np.unique(np.concatenate(xs)) if xs else np.zeros(0)
    x = x[np.isfinite(x)]
    runs = []
    for i, (s, sx) in enumerate(zip(series, xs)):
        at, ok = np.searchsorted(x, sx), np.isfinite(sx)
        runs.append(
            {
                "name": s.name,
                "color": s.color or PALETTE[i % len(PALETTE)],
                **{k: _aligned(getattr(s, k), x.size, at, ok, symlog_y) for k in ("mean", "lo", "hi")},
            }
        )
    ticks = _symlog_ticks(series) if symlog_y and series else None
    return {
        "kind": "stream",
        "title": title,
        "x_title": x_title,
        "y_title": y_title,
        "band_label": band_label,
        "symlog": bool(symlog_y),
        "ticks": None if ticks is None else [_nullable(ticks["tickvals"]), list(ticks["ticktext"])],
        "y_range": fitted_range(series, symlog_y),
        "x": _nullable(x),
        "series": runs,
        "marks": [
            {"x": float(mx), "text": text, "color": color or "grey"}
            for xs_, texts, color in marks
            for mx, text in zip(np.asarray(xs_, dtype=np.float64), texts)
        ],
    }


def _aligned(values, size: int, at: np.ndarray, ok: np.ndarray, symlog_y: bool) -> list:
    """A run's ``values`` (at its own finite x) placed at their index ``at`` in the shared x."""
    out = np.full(size, np.nan)
    v = np.asarray(values, dtype=np.float64)[ok]
    out[at[ok]] = symlog(v) if symlog_y else v
    return _nullable(out)


def _nullable(values: np.ndarray) -> list:
    """A float array as a list with None where it is not finite (JSON has no NaN)."""
    v = np.asarray(values, dtype=np.float64)
    out = np.round(v, 6).tolist()  # a millionth: far below a pixel, and a third of the text
    for i in np.flatnonzero(~np.isfinite(v)):
        out[i] = None
    return out
