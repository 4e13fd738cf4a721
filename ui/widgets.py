"""Small reusable widget groups shared by several pages (layout only)."""

from __future__ import annotations

import streamlit as st

from rlinf.figures import SMOOTHINGS, CurveOptions
from rlinf.stats import BAND_LABELS

ENV_CHOICES = (
    "CliffWalking-v1",
    "CliffWalkingSlippery-v1",
    "FrozenLake-v1",
    "FrozenLake8x8-v1",
    "rlinf/MultiGoal-v0",
    "Taxi-v4",
)
ALGO_NAMES = {"q": "Q-learning", "sarsa": "SARSA", "expected_sarsa": "Expected SARSA", "soft": "Soft Q-learning"}


def curve_options(key: str) -> CurveOptions:
    """Controls for how learning curves are smoothed and summarised over seeds."""
    c1, c2, c3, c4 = st.columns(4)
    smoothing = c1.selectbox(
        "Smoothing", SMOOTHINGS, key=f"{key}-smooth",
        format_func={"ema": "EMA (TensorBoard)", "window": "moving window (study)", "none": "none"}.get,
    )  # fmt: skip
    if smoothing == "ema":
        weight = c2.slider("EMA weight", 0.0, 0.99, 0.9, 0.01, key=f"{key}-ema")
        window = 20
    else:
        weight = 0.9
        window = c2.number_input("Window", 1, 500, 20, key=f"{key}-window", disabled=smoothing == "none")
    band = c3.selectbox("Band over seeds", tuple(BAND_LABELS), index=2, key=f"{key}-band", format_func=BAND_LABELS.get)
    x_axis = c4.selectbox("x axis", ("episodes", "steps"), key=f"{key}-x")
    return CurveOptions(smoothing=smoothing, ema_weight=weight, window=int(window), band=band, x_axis=x_axis)
