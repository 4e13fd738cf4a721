"""The Train page's words say what is (AppTest): Remove all asks before it stops anything, a
stopped run of this browser is offered Continue, a run stopped early is said to be, the cap
that binds is the one named, a tweak names its field as the field does."""

from __future__ import annotations

import pytest
from streamlit.testing.v1 import AppTest
from test_page_train import APP, live, progress_texts, remove_all, run_ids, shown, start, wait_until, widget

from ui import state


@pytest.fixture()
def app(db) -> AppTest:
    at = AppTest.from_file(APP, default_timeout=60)
    at.run()
    assert not at.exception
    yield at
    state.manager().stop_all()


def test_remove_all_asks_before_it_stops_training_runs(app: AppTest):
    start(app, algos=["q"], seeds=1, episodes=100_000, speed=20)
    run = live(app, "q")
    app.button(key="remove-all").click().run()
    warning = [shown(w.value) for w in app.warning]
    assert warning == ["Remove every run from this page, and stop the 1 still training? Each stays in the Run library."]
    assert run.snapshot().status == "running" and run_ids(app) == [run.run_id]  # nothing happened yet
    app.button(key="remove-all-no").click().run()
    assert not app.warning and run.snapshot().status == "running" and run_ids(app) == [run.run_id]
    app.button(key="remove-all").click().run()
    app.button(key="remove-all-yes").click().run()
    assert run_ids(app) == []
    run.join(10)
    assert run.snapshot().status == "stopped"


def test_a_stopped_run_of_this_browser_is_offered_continue_and_others_are_not(app: AppTest):
    start(app, algos=["q"], seeds=1, episodes=100_000, speed=50)
    run = live(app, "q")
    wait_until(app, lambda: run.snapshot().episodes_done > 0)
    app.button(key=f"stop-{run.run_id}").click().run()
    run.join(10)
    wait_until(app, lambda: progress_texts(app)[0].startswith("stopped"))
    other = AppTest.from_file(APP, default_timeout=60)
    other.query_params["run"] = [run.run_id]
    other.run()
    assert progress_texts(other) and not [b for b in other.button if b.key == f"continue-{run.run_id}"]
    stopped_at = run.snapshot().episodes_done
    app.button(key=f"continue-{run.run_id}").click().run()
    again = state.manager().get(run.run_id)
    assert again is not run and again.snapshot().status == "running"
    wait_until(app, lambda: again.snapshot().episodes_done > stopped_at)
    assert progress_texts(app)[0].startswith("running")
    app.button(key=f"stop-{run.run_id}").click().run()  # still this browser's to control


def test_a_preset_run_stopped_early_says_so_beside_its_last_100(app: AppTest):
    app.button(key="preset-Fig. 3.4").click().run()  # 5 seeds at 50 episodes/s
    ids = run_ids(app)
    runs = [state.manager().get(i) for i in ids]
    wait_until(app, lambda: all(r.snapshot().episodes_done >= 150 for r in runs), timeout=60)
    for run_id in ids:
        app.button(key=f"stop-{run_id}").click().run()
    for r in runs:
        r.join(10)
    wait_until(app, lambda: all(t.startswith("stopped") for t in progress_texts(app)))
    caption = next(c.value for c in app.caption if c.value.startswith("Fig. 3.4"))
    for r in runs:
        n = r.snapshot().episodes_done
        assert f"(stopped early, after {n} of its 1000 episodes: episodes {n - 99}–{n})" in caption, caption
    assert "(still training)" not in caption


def test_the_cap_that_binds_is_the_one_named(app: AppTest):
    betas = ",".join(str(b) for b in range(1, state.MAX_PER_SESSION + 2))
    start(app, algos=["soft"], betas=betas, seeds=1, episodes=10)
    (error,) = [shown(e.value) for e in app.error]
    share = state.MAX_PER_SESSION
    assert error == (
        f"{share + 1} runs asked for but this session may start only {share} now "
        f"(a session trains at most {share} at once): stop a run or start fewer"
    )
    assert run_ids(app) == []


def test_a_tweak_out_of_range_is_refused_naming_the_field_as_it_is_labelled(app: AppTest):
    start(app, algos=["soft"], seeds=1, episodes=100_000, speed=20)
    run = live(app, "soft")
    app.session_state["open-tweak"] = True  # the section is lazy: open it
    app.run()
    widget(app, f"tweak-beta-{run.run_id}").set_value(1e6).run()
    # said at once, on the field's own run: no order of its commit and Apply's click can hide it
    assert [shown(e.value) for e in app.error] == ["β must be a number in [0.001, 10000], got 1e+06"]
    assert app.button(key="tweak-apply").disabled
    assert run.snapshot().events == () and run.snapshot().hyper.beta == 1.0
    remove_all(app)


def test_a_large_start_says_its_expected_duration_before_it_trains(app: AppTest):
    app.text_input(key="episodes").set_value("1000000")
    app.select_slider(key="speed").set_value(50)
    app.run()
    said = " ".join(c.value for c in app.caption)
    assert "Start trains for a long time: 1,000,000 episodes ≈ 5 h 33 min at 50 episodes/s" in said
    assert run_ids(app) == []  # said before anything trains
    app.text_input(key="episodes").set_value("1000").run()
    said = " ".join(c.value for c in app.caption)
    assert "long time" not in said and "1,000 episodes ≈ 20 s at 50 episodes/s" in said
