"""ui.jobs.page_job, the one job block of the β-sweep, robustness and fine-tuning pages, run in a
real script (AppTest) with a real RunManager's slot: the mark is set while the job trains and
removed when it ends or fails; the server's shutdown (slots revoked) stops the job and is
shown as a CapacityError naming the job, the mark left for the next visit."""

from __future__ import annotations

from streamlit.testing.v1 import AppTest


def script() -> None:
    import time

    import streamlit as st

    from rlinf.core.cancel import check
    from rlinf.live import CapacityError, RunManager
    from ui import jobs

    manager = RunManager(max_active=2)
    held = manager.take_slot("test job")
    seen, ending = [], st.session_state.ending  # read here: the worker thread has no session

    def work(cancel):
        for _ in range(100):  # 1 s unless cancelled; the script thread shows every 0.2 s meanwhile
            check(cancel)
            if ending == "shutdown":
                manager.shutdown(timeout=0)
            time.sleep(0.01)
        if ending == "failure":
            raise ValueError("the job failed")
        return 42

    try:
        st.session_state.result = jobs.page_job(
            work, held, lambda: seen.append(st.session_state.get("mark")), "test job", mark=("mark", "settings")
        )
    except (CapacityError, ValueError) as exc:
        st.session_state.error = f"{type(exc).__name__}: {exc}"
    st.session_state.seen_while_training = seen[:1]


def run(ending: str) -> AppTest:
    at = AppTest.from_function(script, default_timeout=30)
    at.session_state.ending = ending
    return at.run()


def test_a_job_that_ends_returns_its_result_and_clears_its_mark() -> None:
    at = run("result")
    assert at.session_state.result == 42 and at.session_state.seen_while_training == ["settings"]
    assert "mark" not in at.session_state


def test_a_job_that_fails_raises_its_error_and_clears_its_mark() -> None:
    at = run("failure")
    assert at.session_state.error == "ValueError: the job failed" and "mark" not in at.session_state


def test_the_servers_shutdown_stops_the_job_as_a_capacity_error_and_leaves_the_mark() -> None:
    at = run("shutdown")
    assert at.session_state.error == "CapacityError: the server is shutting down: the test job was stopped"
    assert at.session_state.mark == "settings" and "result" not in at.session_state
