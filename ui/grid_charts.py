"""Grid pictures on a page at their own pixel size: a cell keeps its side (rlinf.viz.plots'
CELL_PX) on every screen, and a picture wider than its column scrolls sideways in its own box
instead of being squeezed (tall, unreadable cells) or cut (a phone showed 5 of 12 columns)."""

from __future__ import annotations

import re

import plotly.graph_objects as go
import streamlit as st

_BOX_CSS = '[class*="st-key-picture-"] { overflow-x: auto; overflow-y: hidden; max-width: 100%; }'
"""A picture's box is never wider than its column, and scrolls sideways."""
_WIDTH_CSS = (
    ".st-key-picture-{key} [data-testid='stElementContainer']:has([data-testid='stPlotlyChart'])"
    " {{ min-width: {px}px; max-width: none; }}"
)
"""Its chart keeps the figure's width (Streamlit would narrow it to the column, and plotly with it);
its caption does not (it wraps to the screen: on a phone a caption as wide as the picture was cut)."""


def row(gap: str = "medium"):
    """A row of pictures that wraps onto the next line when the page is too narrow."""
    return st.container(horizontal=True, gap=gap)


def show(fig: go.Figure, key: str, where=None, caption: str | None = None) -> None:
    """``fig`` (a grid picture with its own width) in a box of its own that scrolls sideways,
    with ``caption`` under it; ``where`` a container or column (the page's main area if None)."""
    box_key = re.sub(r"[^A-Za-z0-9_-]", "-", key)
    css = _BOX_CSS
    if fig.layout.width:
        css += _WIDTH_CSS.format(key=box_key, px=int(fig.layout.width))
    st.html(f"<style>{css}</style>")  # style only: Streamlit puts it in the page's head, it takes no space
    box = (where or st).container(key=f"picture-{box_key}", width="content")
    # theme None: Streamlit's theme re-margins the figure and would squeeze its cells out of square;
    # no toolbar: a grid picture's axes are fixed, and the bar covered the end of a long title
    box.plotly_chart(fig, key=key, width="content", theme=None, config={"displayModeBar": False})
    if caption:
        box.caption(caption)
