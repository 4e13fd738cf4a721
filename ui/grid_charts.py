"""Grid pictures on a page at their own pixel size: a cell keeps its side (rlinf.viz.plots'
CELL_PX) on every screen, and a picture wider than its column scrolls sideways in its own box
instead of being squeezed (tall, unreadable cells) or cut (a phone showed 5 of 12 columns)."""

from __future__ import annotations

import plotly.graph_objects as go
import streamlit as st

_SCROLL_CSS = """<style>
[class*="st-key-picture-"] { overflow-x: auto; overflow-y: hidden; max-width: 100%; }
[class*="st-key-picture-"] > div { width: max-content; }
</style>"""
"""A picture's box scrolls sideways; its content keeps the figure's own width."""


def row(gap: str = "medium"):
    """A row of pictures that wraps onto the next line when the page is too narrow."""
    return st.container(horizontal=True, gap=gap)


def show(fig: go.Figure, key: str, where=None, caption: str | None = None) -> None:
    """``fig`` (a grid picture with its own width) in a box of its own that scrolls sideways,
    with ``caption`` under it; ``where`` a container or column (the page's main area if None)."""
    st.html(_SCROLL_CSS)  # style only: Streamlit puts it in the page's head, it takes no space
    box = (where or st).container(key=f"picture-{key}", width="content")
    box.plotly_chart(fig, key=key, width="content", config={"displaylogo": False})
    if caption:
        box.caption(caption)
