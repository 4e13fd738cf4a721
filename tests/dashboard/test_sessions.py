"""Sessions own their runs (ui/state): several headless sessions (AppTest) on one real manager."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from ui import state


def session_script() -> None:
    """A page that starts runs, lists the session's runs and which it controls, and removes one."""
    import json

    import streamlit as st

    from rlinf.core.config import TrainConfig
    from rlinf.live import CapacityError
    from ui import state

    if st.button("start", key="start"):
        try:
            state.start(TrainConfig(episodes=1_000_000), throttle=20)
        except CapacityError as exc:
            st.error(str(exc))
    remove = st.text_input("remove", key="remove")
    if remove:
        state.remove(remove)
    if st.button("sweep", key="sweep"):
        with state.slot("β sweep") as held:
            st.text(json.dumps({"free_inside": state.free_slots(), "going": not held.revoked}))
            st.stop()  # what Streamlit raises when the tab goes away
    ids = state.session_run_ids()
    st.text(json.dumps({"ids": ids, "controls": [state.controls(i) for i in ids], "free": state.free_slots()}))


def open_session(**query: list[str]) -> AppTest:
    at = AppTest.from_function(session_script, default_timeout=60)
    for name, values in query.items():
        at.query_params[name] = values
    at.run()
    assert not at.exception, at.exception
    return at


def url(at: AppTest, name: str) -> list[str]:
    """The values of one query parameter of the session's URL."""
    value = at.query_params.get(name, [])
    return [value] if isinstance(value, str) else list(value)


def seen(at: AppTest) -> dict:
    return json.loads(at.text[-1].value)


@pytest.fixture
def manager(db: Path):
    mgr = state.manager()
    yield mgr
    mgr.stop_all()


def test_another_session_sees_a_run_read_only_and_cannot_stop_it(manager) -> None:
    a = open_session()
    a.button(key="start").click().run()
    (run_id,) = seen(a)["ids"]
    assert seen(a)["controls"] == [True]
    token = manager.get(run_id).token
    assert url(a, "run") == [run_id] and url(a, "key") == []  # the URL carries the id, never a capability

    b = open_session(run=[run_id])  # B opens A's link: the run is listed, read-only
    assert seen(b) == {"ids": [run_id], "controls": [False], "free": state.MAX_PER_SESSION}
    b.text_input(key="remove").set_value(run_id).run()  # B's "Remove" only drops it from B's view
    assert seen(b)["ids"] == [] and manager.get(run_id).status == "running"

    stolen = open_session(run=[run_id], key=[token])  # even the run's own token in a URL gives nothing
    assert seen(stolen)["controls"] == [False] and url(stolen, "key") == []
    a.text_input(key="remove").set_value(run_id).run()  # its own session removes (and stops) it
    assert seen(a)["ids"] == [] and manager.get(run_id) is None


def test_a_session_gets_its_share_and_slots_count(manager) -> None:
    a = open_session()
    for _ in range(state.MAX_PER_SESSION):
        a.button(key="start").click().run()
    assert seen(a)["free"] == 0 and len(seen(a)["ids"]) == state.MAX_PER_SESSION
    a.button(key="start").click().run()
    assert "this session already trains" in a.error[0].value and len(seen(a)["ids"]) == state.MAX_PER_SESSION
    share, cap = state.MAX_PER_SESSION, state.MAX_ACTIVE
    b = open_session()
    assert seen(b)["free"] == min(share, cap - share)
    b.button(key="sweep").click().run()  # the sweep holds a slot until its script run stops
    assert json.loads(b.text[0].value) == {"free_inside": min(share - 1, cap - share - 1), "going": True}
    assert seen(open_session())["free"] == min(share, cap - share)  # released by st.stop()


def test_bad_and_unknown_run_ids_are_dropped_and_the_list_stays_bounded(manager, db: Path) -> None:
    a = open_session()
    a.button(key="start").click().run()
    (run_id,) = seen(a)["ids"]
    junk = ['=HYPERLINK("x")', "a\nb", "![i](http://127.0.0.1:9/x.png)"] + [f"nope{i}" for i in range(300)]
    b = open_session(run=[*junk, run_id])
    assert seen(b)["ids"] == [run_id] and url(b, "run") == [run_id]
    stored = [f"kept{i}" for i in range(state.MAX_SESSION_RUNS + 20)]
    for run_id in stored:  # more real runs than a session lists
        state.store().create_run(run_id, {"env": "CliffWalking-v1", "algo": "q", "seeds": 1, "seed": 0, "episodes": 1})
    c = open_session(run=stored)
    assert seen(c)["ids"] == stored[-state.MAX_SESSION_RUNS :] == url(c, "run")
