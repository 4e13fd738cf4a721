"""Small reusable widget groups shared by several pages (layout only)."""

from __future__ import annotations

import hashlib

import streamlit as st

from rlinf.core import labels
from rlinf.core.config import ConfigError
from rlinf.core.stats import BAND_LABELS
from rlinf.viz.figures import SMOOTHINGS, CurveOptions
from ui.keep import keep
from ui.number_fields import whole
from ui.text import plain

ENV_CHOICES = (
    "CliffWalking-v1",
    "CliffWalkingSlippery-v1",
    "FrozenLake-v1",
    "FrozenLake8x8-v1",
    "rlinf/MultiGoal-v0",
    "Taxi-v4",
)
ALGO_NAMES = labels.ALGO_NAMES


def curve_options(key: str) -> CurveOptions:
    """Controls for how learning curves are smoothed and summarised over seeds (kept across pages)."""
    c1, c2, c3, c4 = st.columns(4)
    smoothing = c1.selectbox(
        "Smoothing",
        SMOOTHINGS,
        key=keep(f"{key}-smooth", "ema"),
        format_func={"ema": "EMA (TensorBoard)", "window": "moving window (study)", "none": "none"}.get,
    )
    if smoothing == "ema":
        weight = c2.slider("EMA weight", 0.0, 0.99, step=0.01, key=keep(f"{key}-ema", 0.9))
        window = 20
    else:
        weight = 0.9
        window = c2.number_input(
            "Window",
            value=None,
            step=1.0,
            format="%g",
            key=keep(f"{key}-window", 20.0),
            disabled=smoothing == "none",
            help="Allowed: 1..10,000 episodes",
        )
        try:
            window = whole("window", window, 1, 10_000)
        except ConfigError as exc:
            st.error(plain(f"{exc}; using 20"))
            window = 20
    band = c3.selectbox(
        "Band over seeds", tuple(BAND_LABELS), key=keep(f"{key}-band", "ci95"), format_func=BAND_LABELS.get
    )
    x_axis = c4.selectbox("x axis", ("episodes", "steps"), key=keep(f"{key}-x", "episodes"))
    return CurveOptions(smoothing=smoothing, ema_weight=weight, window=int(window), band=band, x_axis=x_axis)


def _signature(ids: list[str], names: dict[str, str]) -> str:
    """Streamlit identifies a picker's options by their displayed text: a picker is keyed by
    the texts it shows, so a run whose label changes (a tweak) never leaves a stale choice."""
    return hashlib.sha1("\x1f".join(names.get(i, i) for i in ids).encode()).hexdigest()[:10]


def pick_run(where, label: str, ids: list[str], names: dict[str, str], key: str) -> str:
    """One run by id, shown by its current label; the choice survives label changes."""
    widget_key, before = f"{key}-{_signature(ids, names)}", st.session_state.get(f"{key}-widget")
    chosen = st.session_state.get(f"{key}-chosen")
    if before not in (None, widget_key) and st.session_state.get(before) in ids:
        chosen = st.session_state[before]  # picked as the labels changed: the pick, not the old choice
    index = ids.index(chosen) if chosen in ids else 0
    value = where.selectbox(label, ids, index=index, format_func=lambda i: names.get(i, i), key=widget_key)
    st.session_state[f"{key}-chosen"], st.session_state[f"{key}-widget"] = value, widget_key
    return value


def pick_runs(
    where, label: str, ids: list[str], names: dict[str, str], key: str, limit: int | None = None
) -> list[str]:
    """Several runs by id: what the user chose stays chosen, runs new on screen join (up to
    ``limit`` chosen by default), runs gone from screen leave."""
    before = st.session_state.get(f"{key}-chosen")
    shown = st.session_state.get(f"{key}-widget")
    if shown and isinstance(picked := st.session_state.get(shown), list):
        before = picked  # the last pick, also when it was made as the labels (so the key) changed
    seen = st.session_state.get(f"{key}-seen", [])
    if before is None:
        default = ids[:limit]
    else:
        default = [i for i in ids if i in before or i not in seen]
        default = default[: max(limit or len(default), len([i for i in default if i in before]))]
    widget_key = f"{key}-{_signature(ids, names)}-{_signature(default, names)}"
    value = where.multiselect(label, ids, default=default, format_func=lambda i: names.get(i, i), key=widget_key)
    st.session_state[f"{key}-chosen"], st.session_state[f"{key}-seen"] = value, list(ids)
    st.session_state[f"{key}-widget"] = widget_key
    return value
