"""A run picker is keyed by the labels it shows (ui.widgets): a run whose label changes while the
user picks (a tweak lands in the next chunk) must keep the user's pick, not the older choice."""

from __future__ import annotations

from streamlit.testing.v1 import AppTest


def one_run_script() -> None:
    import streamlit as st

    from ui import widgets

    names = st.session_state.setdefault("names", {"a": "run A", "b": "run B"})
    st.write(widgets.pick_run(st, "Run", ["a", "b"], dict(names), "one"))


def many_runs_script() -> None:
    import streamlit as st

    from ui import widgets

    names = st.session_state.setdefault("names", {"a": "run A", "b": "run B", "c": "run C"})
    st.write(",".join(widgets.pick_runs(st, "Runs", ["a", "b", "c"], dict(names), "many")))


def relabel_a(at: AppTest) -> None:
    """What a tweak does on the server between two page runs: run a's label changes."""
    at.session_state["names"] = {**at.session_state["names"], "a": "run A (α 0.5→0.3)"}


def test_a_run_picked_as_its_label_changes_stays_picked():
    at = AppTest.from_function(one_run_script).run()
    assert at.markdown[0].value == "a"
    relabel_a(at)
    at.selectbox[0].set_value("b").run()
    assert at.markdown[0].value == "b" and at.selectbox[0].format_func("a") == "run A (α 0.5→0.3)"
    at.run()
    assert at.markdown[0].value == "b"


def test_runs_picked_as_a_label_changes_stay_picked():
    at = AppTest.from_function(many_runs_script).run()
    assert at.markdown[0].value == "a,b,c"
    relabel_a(at)
    at.multiselect[0].set_value(["a"]).run()
    assert at.markdown[0].value == "a"
    at.run()
    assert at.markdown[0].value == "a"
