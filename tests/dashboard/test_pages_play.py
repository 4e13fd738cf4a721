"""The Play page headless (AppTest): a browser sees only its own sets, the fit's numbers are the
library's, the IRL draws the true and the recovered reward and the policy, the ceilings are stated."""

from __future__ import annotations

import json
import re

import numpy as np
from streamlit.testing.v1 import AppTest

from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.mdp import compile_env
from rlinf.core.policy import softmax_policy
from rlinf.store.demos import MAX_DEMOS, MAX_DEMOS_PER_OWNER, DemoStore
from rlinf.store.identities import keyed, load_secret
from rlinf.store.runstore import RunStore
from rlinf.study.rationality import compare
from tests.conftest import APP
from tests.dashboard.test_pages_multigoal import decoded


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
    owner = keyed(load_secret(db), at.session_state["_browser_given"])  # ui.identity: as the store keeps it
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
    assert all(line in text for line in expected.verdict_lines()) and "γ = 0.99" in text
    assert expected.headline() in [unescaped(h.value) for h in at.subheader]  # the section opens with it
    assert expected.headline().startswith("The soft-optimal model explains this play better")  # sampled at β = 3
    for element in (*at.caption, *at.subheader):
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words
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
    recovered = json.loads(at.get("plotly_chart")[2].proto.spec)
    assert recovered["layout"]["title"]["text"].endswith("blank: not identified")
    moves = {0: (-1, 0), 1: (0, 1), 2: (1, 0), 3: (0, -1)}  # the cell each move enters, by the grid's geometry
    entered = set()
    for state, action in zip(mine.state, mine.action):
        (r, c), (dr, dc) = divmod(int(state), 12), moves[int(action)]
        entered.add(min(max(r + dr, 0), 3) * 12 + min(max(c + dc, 0), 11))
    z = np.asarray(decoded(recovered["data"][0]["z"]), dtype=float).ravel()
    assert np.isnan(z).sum() == 48 - len(entered)


def test_the_fit_holds_a_slot_and_is_refused_when_none_is_free(db, captions):
    """A fit trains (soft value iteration per β): like every job it takes one of the server's
    slots, so four tabs fitting at once count against RLINF_MAX_RUNS."""
    from ui import state

    at, _ = open_play(db, [("mine", 1)])
    mgr = state.manager()
    held = [mgr.take_slot("test") for _ in range(mgr.free_slots())]
    try:
        at.button(key="play-fit").click()
        at.run()
        assert not at.exception, [e.message for e in at.exception]
        assert [unescaped(e.value) for e in at.error] == [
            f"{mgr.max_active} runs are already training (this server's cap is {mgr.max_active}): "
            f"{mgr.next_free()}; stop or wait for one, then run the β and ε fit"
        ]
        assert "play-fit-result" not in at.session_state
    finally:
        for slot in held:
            slot.release()
    free = mgr.free_slots()
    at.button(key="play-fit").click()
    at.run()
    assert "play-fit-result" in at.session_state and mgr.free_slots() == free  # taken, then given back
