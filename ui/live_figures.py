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
import shutil
import tempfile
from pathlib import Path

import plotly
import plotly.graph_objects as go
import plotly.io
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


_component = components.declare_component("live_figures", path=_served_dir())


def figure_json(fig: go.Figure, width: str | None = None) -> str:
    """What the browser needs to draw ``fig``, as JSON: its traces and layout, and its CSS width
    (the figure's own pixel width if it has one, else the whole row)."""
    d = fig.to_plotly_json()
    layout = dict(d["layout"])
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
    return plotly.io.json.to_json_plotly({"data": d["data"], "layout": layout, "width": width})


def show(figures: list[str], key: str) -> None:
    """Draw ``figures`` (from :func:`figure_json`) side by side, wrapping, in one frame; the same
    ``key`` on the next run updates these charts instead of making new ones."""
    _component(figures="[" + ",".join(figures) + "]", slot=key, key=key, default=None)
