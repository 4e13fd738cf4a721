"""Figures that update in place while runs train.

``st.plotly_chart`` hashes the figure into the element's id, so every refresh of a live chart
is a new element: the browser throws the chart away and draws a new one (about a tenth of a
second of its main thread per chart per second), and the user's zoom is lost. This component
keeps one chart node per figure and hands each refresh to ``Plotly.react``, which redraws only
what changed. It also skips Streamlit's second validation of the figure (``st.plotly_chart``
rebuilds a validated ``go.Figure`` from it).
"""

from __future__ import annotations

import atexit
import base64
import functools
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import plotly
import plotly.graph_objects as go
import streamlit.components.v1 as components

ASSETS = Path(__file__).with_name("live_figures_assets")
PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


def _served_dir() -> str:
    """Streamlit serves a component from one directory and refuses symlinks that leave it, so
    the page, its script and the installed plotly's plotly.min.js (no CDN: the server may have
    no internet) are copied into a private temporary directory, once per server process."""
    served = Path(tempfile.mkdtemp(prefix="rlinf-live-figures-"))
    for f in ASSETS.iterdir():
        shutil.copyfile(f, served / f.name)
    shutil.copyfile(PLOTLY_JS, served / "plotly.min.js")
    atexit.register(shutil.rmtree, served, ignore_errors=True)
    return str(served)


@functools.cache
def _component():
    """Declared at the first draw, inside a script run: the server imports app.py (for its
    ``app``) before Streamlit's runtime exists, and a component declared then is never served."""
    return components.declare_component("live_figures", path=_served_dir())


def figure_json(fig: go.Figure | dict, width: str | None = None, name: str = "") -> str:
    """What the browser needs to draw ``fig``, as JSON: its traces and layout, its CSS width
    (the figure's own pixel width if it has one, else the whole row) and its accessible
    ``name``. Numeric arrays travel as plotly.js typed arrays (base64), as plotly's own
    ``to_json`` writes them, but without its deep copy of the figure (a third of a live tick's
    server time under a class's load)."""
    # A figure's own dicts (rlinf.viz builds figures from plain dicts), or the dicts themselves.
    data, layout = (fig["data"], dict(fig["layout"])) if isinstance(fig, dict) else (fig._data, dict(fig._layout))
    if isinstance(layout.get("template"), str):  # a template name means nothing to plotly.js
        del layout["template"]
    # The user's zoom and legend clicks survive refreshes; an axis's zoom until its quantity or
    # scale (its title) changes.
    layout.setdefault("uirevision", "live")
    for axis in ("xaxis", "yaxis"):
        if axis in layout:
            layout[axis] = {"uirevision": repr(layout[axis].get("title")), **layout[axis]}
    if width is None:
        width = f"{layout['width']}px" if layout.get("width") else "100%"
    spec = {"data": _typed(data), "layout": _typed(layout), "width": width, "name": name}
    return json.dumps(spec, separators=(",", ":"))


_KEPT_AS_LISTS = {"range"}  # plotly.js reads these as plain arrays (plotly's to_json skips them too)


def _typed(obj, key: str = ""):
    """``obj`` with every numeric numpy array as a plotly.js typed array and numpy scalars as numbers."""
    if isinstance(obj, dict):
        return {k: _typed(v, k) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_typed(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if key in _KEPT_AS_LISTS or obj.size == 0 or obj.dtype.kind not in "iuf":
            return obj.tolist()
        if obj.dtype.kind in "iu" and np.iinfo(np.int32).min <= obj.min() and obj.max() <= np.iinfo(np.int32).max:
            obj = obj.astype(np.int32)
        elif obj.dtype != np.float32:
            obj = obj.astype(np.float64)
        spec = {"dtype": {"float64": "f8", "float32": "f4", "int32": "i4"}[obj.dtype.name]}
        spec["bdata"] = base64.b64encode(np.ascontiguousarray(obj)).decode("ascii")
        if obj.ndim > 1:
            spec["shape"] = ", ".join(map(str, obj.shape))
        return spec
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def show(figures: list[str], key: str, title: str, feed: dict | None = None) -> None:
    """Draw ``figures`` (from :func:`figure_json`) side by side, wrapping, in one frame titled
    ``title`` (its accessible name); the same ``key`` on the next run updates these charts
    instead of making new ones. With ``feed`` (url, token, every, runs: ui.live_feed), the frame
    also draws the run lines above the charts and keeps both live from the feed; it returns a new
    number when it saw a run's status change."""
    args = {"feed": json.dumps(feed, separators=(",", ":"))} if feed is not None else {}
    _component()(figures="[" + ",".join(figures) + "]", slot=key, key=key, title=title, default=None, **args)
