"""The Play page's grid: a small Streamlit component that steps the world in the browser (each
move drawn at once, no rerun) and hands finished episodes to the page.

Its page and script are served from ``play_grid_assets`` (no outside requests). The component
returns the episodes it has not yet been told are handled (``acked``), each ``{"id", "steps":
[[state, action, reward, next_state], ...], "cut"}``; they are untrusted input, checked by
:func:`rlinf.core.demos.from_steps` and against the world before anything is stored.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import streamlit.components.v1 as components

ASSETS = Path(__file__).with_name("play_grid_assets")


@functools.cache
def _component():
    """Declared at the first draw, inside a script run (see ui.live_figures)."""
    return components.declare_component("play_grid", path=str(ASSETS))


def play(model: dict, *, max_steps: int, acked: list[str], key: str) -> list[dict]:
    """Draw the grid of ``model`` (rlinf.viz.human.play_model) and return the finished episodes
    it still holds."""
    value = _component()(
        model=json.dumps(model, separators=(",", ":")),
        max_steps=int(max_steps),
        acked=json.dumps(acked),
        key=key,
        default=None,
    )
    episodes = value.get("episodes") if isinstance(value, dict) else None
    return episodes if isinstance(episodes, list) else []
