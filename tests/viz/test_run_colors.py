"""A distinct colour per run shown together, and a word where two curves are one."""

from __future__ import annotations

import numpy as np
from streamlit.testing.v1 import AppTest

from rlinf.core.history import History
from rlinf.viz import figures
from rlinf.viz.plots import PALETTE, run_color


def test_no_two_runs_share_a_colour_however_many():
    colors = [run_color(i) for i in range(300)]
    assert len(set(colors)) == 300 and colors[: len(PALETTE)] == [c.upper() for c in PALETTE]


def _session_colors(n: int) -> dict[str, str]:
    """ui.colors.run_colors in a real script run (it keeps a session's choices)."""

    def script(n: int) -> None:
        import streamlit as st

        from ui.colors import run_colors

        st.session_state["out"] = run_colors([f"run{i}" for i in range(n)])

    at = AppTest.from_function(script, args=(n,))
    at.run()
    assert not at.exception
    return at.session_state["out"]


def test_a_session_gives_twelve_runs_twelve_colours():
    colors = _session_colors(12)
    assert len(set(colors.values())) == 12  # the 11th and 12th no longer repeat the 1st and 2nd


def _history(returns: np.ndarray) -> History:
    seeds, n = returns.shape
    zeros = np.zeros((seeds, n))
    per = np.zeros(n)
    return History.from_arrays(
        returns=returns, lengths=zeros, truncated=zeros, entropy=zeros, epsilon=per, alpha=per, beta=per, world_rev=per
    )


def test_two_identical_runs_are_said_to_coincide_in_both_charts():
    same = np.random.default_rng(0).normal(-20, 3, size=(5, 100))
    other = same + 1.0
    sources = [("Q-learning (Fig. 3.4)", _history(same)), ("Q-learning (Fig. 3.5)", _history(same.copy()))]
    sources.append(("soft Q", _history(other)))
    opts = figures.CurveOptions()
    plotly = figures.curves_spec(sources, opts)["layout"]["legend"]["title"]["text"]
    stream = figures.streaming_spec(sources, opts)["band_label"]
    said = "Q-learning (Fig. 3.4) and Q-learning (Fig. 3.5) coincide (one curve)"
    assert said in stream and said in plotly and "soft Q" not in stream
    assert "coincide" not in figures.streaming_spec(sources[1:], opts)["band_label"]
