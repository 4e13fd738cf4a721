"""The Play page headless (AppTest): a browser sees only its own sets, the fit's numbers are the
library's, the IRL draws the true and the recovered reward and the policy, the ceilings are stated."""

from __future__ import annotations

import re

from streamlit.testing.v1 import AppTest

from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.mdp import compile_env
from rlinf.core.policy import softmax_policy
from rlinf.store.demos import MAX_DEMOS, MAX_DEMOS_PER_OWNER, DemoStore
from rlinf.store.runstore import RunStore
from rlinf.study.rationality import compare
from tests.conftest import APP


def unescaped(text: str) -> str:
    return re.sub(r"\\(.)", r"\1", text)


def stored(db, owner: str, demo_id: str, seed: int) -> demos.Demos:
    mdp = compile_env("CliffWalking-v1")
    pi = softmax_policy(solve(mdp, "soft", beta=3.0, gamma=0.95).q)
    d = demos.sample(mdp, pi, episodes=12, max_steps=200, seed=seed, demo_id=demo_id)
    with RunStore(db) as runs:
        store = DemoStore(runs)
        store.import_sets(d, "CliffWalking-v1", None)
        runs.transaction(
            lambda c: c.execute("UPDATE demos SET owner = ? WHERE demo_id = ?", (owner, demo_id)), write=True
        )
    return d


def open_play(db, sets: list[tuple[str, int]]) -> tuple[AppTest, dict[str, demos.Demos]]:
    """The page in a fresh session whose browser owns ``sets`` (demo id, seed); one more set
    belongs to another browser."""
    at = AppTest.from_file(APP, default_timeout=180)
    at.run()
    at.switch_page("pages/play.py")
    at.run()
    owner = at.session_state["_browser_given"]  # ui.identity: the id this session gave its browser
    kept = {demo_id: stored(db, owner, demo_id, seed) for demo_id, seed in sets}
    stored(db, "someone-else", "theirs", seed=9)
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    return at, kept


def test_the_page_states_its_ceilings_and_lists_only_this_browsers_sets(db, captions):
    at, kept = open_play(db, [("mine", 1)])
    mine = kept["mine"]
    text = unescaped(captions(at))
    assert f"one browser keeps at most {MAX_DEMOS_PER_OWNER} sets" in text and f"at most {MAX_DEMOS} sets" in text
    table = at.dataframe[0].value
    assert table["set"].tolist() == ["mine"] and table["steps"].tolist() == [mine.n_steps]
    assert at.selectbox(key="play-study-CliffWalking-v1").options == ["mine"]


def test_fit_and_irl_show_the_librarys_numbers(db, captions):
    at, kept = open_play(db, [("mine", 1)])
    mine = kept["mine"]
    at.button(key="play-fit").click()
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    expected = compare(compile_env("CliffWalking-v1"), mine, 0.95)
    text = unescaped(captions(at))
    assert expected.verdict() in text and "γ = 0.99" in text
    assert "ties first" in text and "held out and replicated" in text  # the conventions are stated
    assert len(at.get("plotly_chart")) == 1  # the profile likelihood
    table = next(d.value for d in at.dataframe if "nats per step" in d.value.columns)
    assert not table.isna().any().any()  # a null cell is drawn as "None"
    assert f"{expected.soft.loglik_per_step:.4f}" in table["nats per step"].tolist()
    at.button(key="play-irl").click()
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    assert len(at.get("plotly_chart")) == 4  # profile, true reward, recovered reward, policy
    assert "under the recovered reward" in unescaped(captions(at))
