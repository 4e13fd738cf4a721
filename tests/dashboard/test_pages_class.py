"""The Class page headless (AppTest) with two browsers: each opts in, sees the other as a numbered
player and itself marked, and the verdict is the library's over the players who share."""

from __future__ import annotations

from streamlit.testing.v1 import AppTest

from rlinf.core.mdp import compile_env
from rlinf.store.demos import DemoStore
from rlinf.store.identities import keyed, load_secret
from rlinf.store.runstore import RunStore
from rlinf.study.class_view import class_verdict, headline, players
from tests.conftest import APP
from tests.dashboard.test_pages_play import stored, unescaped


def browser(db, seed: int) -> tuple[AppTest, str]:
    """A fresh session (one browser) on the Class page, owning one stored set of 12 episodes."""
    at = AppTest.from_file(APP, default_timeout=180)
    at.run()
    at.switch_page("pages/class_view.py")
    at.run()
    owner = keyed(load_secret(db), at.session_state["_browser_given"])  # ui.identity: as the store keeps it
    stored(db, owner, f"set-{seed}", seed)
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    return at, owner


def test_two_browsers_share_and_each_sees_the_other_anonymously(db):
    a, owner_a = browser(db, 1)
    b, owner_b = browser(db, 2)
    assert a.dataframe[0].value.empty  # nobody shares yet
    a.checkbox(key="class-share").check()
    a.run()
    b.checkbox(key="class-share").check()
    b.run()
    a.run()
    rows_a, rows_b = a.dataframe[0].value, b.dataframe[0].value
    assert rows_a["player"].tolist() == rows_b["player"].tolist() == ["player 1", "player 2"]
    assert rows_a["you"].tolist() == ["← you", ""] and rows_b["you"].tolist() == ["", "← you"]
    text = " ".join(str(v) for v in (*rows_a.to_numpy().ravel(),))
    assert owner_a not in text and owner_b not in text  # no browser id is shown
    with RunStore(db) as runs:
        sets = [DemoStore(runs).get(f"set-{s}")[1] for s in (1, 2)]
    group = players(compile_env("CliffWalking-v1"), sets)
    assert unescaped(a.subheader[0].value) == headline(group, class_verdict(group))
    assert "too few players" in unescaped(a.subheader[0].value)
    b.checkbox(key="class-share").uncheck()
    b.run()
    a.run()
    assert a.dataframe[0].value["player"].tolist() == ["player 1"]
