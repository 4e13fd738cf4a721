"""ui.train_now, the one job block of the β-sweep, robustness and fine-tuning pages, run in a real
script (AppTest) with the server's real slots: the running mark is set while the job trains and
removed when it ends or fails, the bar reads the work's count, and the slot is released."""

from __future__ import annotations

from streamlit.testing.v1 import AppTest


def script() -> None:
    import time

    import streamlit as st

    from rlinf.core.cancel import check
    from ui import state
    from ui.train_now import train_now

    ending, seen = st.session_state.ending, []  # read here: the worker thread has no session

    def work(cancel, on_progress):
        for step in range(50):  # 0.5 s; the script thread shows the bar every 0.2 s meanwhile
            check(cancel)
            on_progress(step, 50)
            time.sleep(0.01)
        if ending == "failure":
            raise ValueError("the job failed")
        return 42

    def says(done: int, total: int) -> str:
        seen.append(st.session_state.get("mark"))
        return f"{done} of {total}"

    try:
        st.session_state.result = train_now("test job", work, says, 50, running=("mark", "settings"))
    except ValueError as exc:
        st.session_state.error = str(exc)
    st.session_state.seen_while_training = seen[-1:]
    st.session_state.free_after = state.free_slots()


def run(ending: str) -> AppTest:
    at = AppTest.from_function(script, default_timeout=30)
    at.session_state.ending = ending
    return at.run()


def test_a_job_that_ends_returns_its_result_clears_its_mark_and_its_slot() -> None:
    at = run("result")
    assert at.session_state.result == 42 and at.session_state.seen_while_training == ["settings"]
    assert "mark" not in at.session_state and at.session_state.free_after >= 1
    assert not at.exception


def test_a_job_that_fails_raises_its_error_and_clears_its_mark() -> None:
    at = run("failure")
    assert at.session_state.error == "the job failed" and "mark" not in at.session_state
