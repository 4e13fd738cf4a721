"""The Train page headless (AppTest): what it shows must be exactly what happened.

Start runs, tick, see progress and figures change; a tweak changes only what was touched (and
the record says so); every typed value is either used or refused in one line; selections,
captions and settings follow the runs on screen; interrupted runs can be continued in place.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.config import TrainConfig
from rlinf.store import saving
from rlinf.store.runstore import RunStore

APP = str(Path(__file__).resolve().parents[2] / "app.py")


@pytest.fixture()
def app(db: Path) -> AppTest:
    at = AppTest.from_file(APP, default_timeout=60)
    at.run()
    assert not at.exception
    return at


def shown(markdown: str) -> str:
    """What a markdown element displays: user text reaches it backslash-escaped (ui.text.plain)."""
    return re.sub(r"\\(.)", r"\1", markdown)


def live_lines(at: AppTest) -> list[dict]:
    """The live view's run lines as the page drew them (ui.live_feed: the frame then keeps them
    live from the feed, which serves the same lines)."""
    for element in at.get("component_instance"):
        args = json.loads(element.proto.json_args)
        if args.get("slot") == "curves":
            return json.loads(args["feed"])["runs"]
    return []


def progress_texts(at: AppTest) -> list[str]:
    """Each run line's "status · episode n/N"."""
    return [line["progress"] for line in live_lines(at)]


def live_figures(at: AppTest, slot: str) -> list[dict]:
    """The figures a live-figures component (ui.live_figures) was given, e.g. slot "curves"."""
    for element in at.get("component_instance"):
        args = json.loads(element.proto.json_args)
        if args.get("slot") == slot:
            return json.loads(args["figures"])
    raise AssertionError(f"no live figures {slot!r} on the page")


def chart(at: AppTest, index: int = 0) -> dict:
    """The curves in the order drawn: return, episode length, entropy."""
    return live_figures(at, "curves")[index]


def curve_end(at: AppTest) -> float:
    """The last episode drawn on the return chart, read from the chart's spec."""
    spec = chart(at)
    x = np.array([np.nan if v is None else v for v in spec["x"]], dtype=np.float64)
    drawn = [np.array([v is not None for v in s["mean"]]) for s in spec["series"]]
    return max(float(x[d].max()) for d in drawn if d.any())


def curve_drawn(at: AppTest) -> bool:
    """Whether the return chart has drawn a point of any run yet."""
    return any(v is not None for s in chart(at)["series"] for v in s["mean"])


def wait_until(at: AppTest, predicate, timeout: float = 40.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        at.run()  # one run_every tick
        assert not at.exception, at.exception
        if predicate():
            return
        time.sleep(0.3)
    raise AssertionError(f"condition not met; progress {progress_texts(at)}")


KINDS = ("number_input", "text_input", "selectbox", "multiselect", "select_slider", "slider", "toggle", "radio")


def widget(at: AppTest, key: str):
    """The widget with this key, whatever its kind."""
    for kind in KINDS:
        try:
            return getattr(at, kind)(key=key)
        except KeyError:
            continue
    raise KeyError(key)


TEXT_FIELDS = ("seeds", "episodes")
"""Counts are typed as text (a letter typed there is quoted as typed in the error)."""


def start(at: AppTest, **fields) -> None:
    """Fill the form's fields (widget key -> value; counts as typed) and press Start."""
    for key, value in fields.items():
        widget(at, key).set_value(str(value) if key in TEXT_FIELDS else value)
    at.button(key="start").click().run()
    assert not at.exception, at.exception


def run_ids(at: AppTest) -> list[str]:
    """The URL's run ids (AppTest gives one value back as a plain str)."""
    ids = at.query_params.get("run", [])
    return [ids] if isinstance(ids, str) else list(ids)


def live(at: AppTest, prefix: str):
    from ui import state

    run_id = next(i for i in run_ids(at) if i.startswith(prefix))
    return state.manager().get(run_id)


def test_start_tick_stream_stop_download(app: AppTest):
    start(app, episodes=3000, speed=50)
    assert not app.error
    running = lambda: len(progress_texts(app)) == 2 and all("running" in t for t in progress_texts(app))
    wait_until(app, lambda: running() and curve_drawn(app))  # a loaded machine: the first chunk may come late
    first = curve_end(app)
    wait_until(app, lambda: curve_end(app) > first)
    for key in [b.key for b in app.button if (b.key or "").startswith("stop-") and not b.disabled]:
        app.button(key=key).click().run()
    wait_until(app, lambda: all(t.startswith(("stopped", "done")) for t in progress_texts(app)))
    labels = [b.label for b in app.get("download_button")]
    assert labels == ["Download episodes CSV", "Download Q-table CSV", "Download episodes Parquet"]


def tweak(at: AppTest, run_id: str, **values) -> None:
    """Edit only the given fields of the tweak panel and press Apply."""
    at.session_state["open-tweak"] = True  # the section is lazy: open it
    at.run()
    next(w for w in at.selectbox if (w.key or "").startswith("tweak-run-")).set_value(run_id).run()
    for name, value in values.items():
        widget(at, f"tweak-{name}-{run_id}").set_value(value)
    at.run()
    at.button(key="tweak-apply").click().run()
    assert not at.exception, at.exception
    assert not at.error, [e.value for e in at.error]


def test_stop_is_answered_by_the_click_itself(app: AppTest):
    """The page run that handles the click already shows the run stopping (or stopped) with its
    Stop and Pause disabled: the user never sees a clicked Stop still offered."""
    start(app, algos=["q"], seeds=200, episodes=100_000, speed="max")
    run_id = run_ids(app)[0]
    wait_until(app, lambda: progress_texts(app)[0].startswith("running"))
    app.button(key=f"stop-{run_id}").click().run()
    assert progress_texts(app)[0].split(" · ")[0] in ("stopping", "stopped")
    assert app.button(key=f"stop-{run_id}").disabled and app.button(key=f"pause-{run_id}").disabled
    wait_until(app, lambda: progress_texts(app)[0].startswith("stopped"))
    assert not app.button(key=f"remove-{run_id}").disabled


def test_a_tweak_changes_only_what_was_touched_and_labels_follow(app: AppTest):
    start(app, algos=["soft"], seeds=1, episodes=100_000, speed=200)
    run = live(app, "soft")
    wait_until(app, lambda: run.snapshot().episodes_done > 40)

    app.session_state["open-tweak"] = True
    app.run()
    eps_field = widget(app, f"tweak-epsilon-{run.run_id}").value
    first = run.snapshot().episodes_done
    wait_until(app, lambda: run.snapshot().episodes_done > first + 20)  # ε decays, the page reruns
    assert widget(app, f"tweak-epsilon-{run.run_id}").value == eps_field  # filled once, not every run
    tweak(app, run.run_id, beta=10.0)
    wait_until(app, lambda: any(e.param == "beta" for e in run.snapshot().events))
    assert widget(app, f"tweak-beta-{run.run_id}").value == 10.0  # the panel shows the run's β now
    tweak(app, run.run_id, epsilon=0.05)
    wait_until(app, lambda: any(e.param == "epsilon" for e in run.snapshot().events))
    tweak(app, run.run_id, alpha=0.3)
    wait_until(app, lambda: any(e.param == "alpha" for e in run.snapshot().events))
    snap = run.snapshot()
    wait_until(app, lambda: run.snapshot().episodes_done > snap.events[-1].episode + 5)
    run.stop()

    snap = run.snapshot()
    assert [e.param for e in snap.events] == ["beta", "epsilon", "alpha"]  # nothing else was sent
    at = {e.param: e.episode for e in snap.events}
    h, n = snap.history, snap.history.n
    episodes = np.arange(n)
    schedule = np.maximum(0.9 - 0.001 * episodes, 0.1)
    np.testing.assert_array_equal(h.beta[:n], np.where(episodes < at["beta"], 1.0, 10.0))
    np.testing.assert_allclose(h.epsilon[: at["epsilon"]], schedule[: at["epsilon"]])  # untouched by β
    np.testing.assert_array_equal(h.epsilon[at["epsilon"] : n], 0.05)
    np.testing.assert_array_equal(h.alpha[:n], np.where(episodes < at["alpha"], 0.8, 0.3))
    table = snap.episode_table()  # the CSV's columns say the same
    np.testing.assert_array_equal(table["beta"], h.beta[:n])
    np.testing.assert_array_equal(table["epsilon"], h.epsilon[:n])

    app.run()
    assert snap.label == "Soft Q-learning β 1→10 · ε→0.05 · α 0.8→0.3"
    assert any(t.value.startswith(snap.label) for t in app.text)  # the run table
    assert snap.label in [s["name"] for s in chart(app)["series"]]  # the chart's legend
    marks = chart(app)["marks"]
    assert len(marks) == 3 and all(m["text"].startswith(snap.label + ": ") for m in marks)  # β, ε and α


def test_a_typed_value_equal_to_the_stale_fill_is_still_applied(app: AppTest):
    """The ε field keeps the value it was filled with while the run's ε decays; typing that value
    back freezes ε there (the run's ε differs), it is not 'nothing changed'."""
    start(app, algos=["q"], seeds=1, episodes=100_000, speed=200)
    run = live(app, "q")
    wait_until(app, lambda: run.snapshot().episodes_done > 10)
    app.session_state["open-tweak"] = True
    app.run()
    filled = widget(app, f"tweak-epsilon-{run.run_id}").value
    first = run.snapshot().episodes_done
    wait_until(app, lambda: run.snapshot().episodes_done > first + 60)  # ε has decayed by >= 0.06
    widget(app, f"tweak-epsilon-{run.run_id}").set_value(0.5).run()  # typed, then typed back
    widget(app, f"tweak-epsilon-{run.run_id}").set_value(filled).run()
    assert not app.button(key="tweak-apply").disabled
    app.button(key="tweak-apply").click().run()
    wait_until(app, lambda: run.snapshot().events)
    run.stop()
    assert [(e.param, e.value) for e in run.snapshot().events] == [("epsilon", filled)]
    assert any(f"ε → {filled:g}" in s.value for s in app.success)


def test_a_tweak_result_shows_under_its_own_run_and_a_finished_run_takes_none(app: AppTest):
    start(app, algos=["q", "soft"], seeds=1, episodes=100_000, speed=200)
    q, soft = live(app, "q"), live(app, "soft")
    wait_until(app, lambda: q.snapshot().episodes_done > 5)
    tweak(app, q.run_id, alpha=0.3)
    assert [s.value for s in app.success] == [
        "Applied α → 0.3 from the next chunk; the CSV records each β, ε or α change in its episode's row."
    ]
    next(w for w in app.selectbox if (w.key or "").startswith("tweak-run-")).set_value(soft.run_id).run()
    assert not app.success  # the message was about the Q-learning run
    soft.stop()
    wait_until(app, lambda: soft.snapshot().status == "stopped")
    widget(app, f"tweak-speed-{soft.run_id}").set_value(10).run()
    app.button(key="tweak-apply").click().run()
    assert [shown(e.value) for e in app.error] == ["that run is stopped: there is no next chunk to apply a change to"]
    assert soft.throttle == 200.0 and not soft.snapshot().events
    q.stop()


def test_a_tweak_queued_on_a_paused_run_then_stopped_is_said_not_applied(app: AppTest):
    start(app, algos=["soft"], seeds=1, episodes=100_000, speed=20)
    run = live(app, "soft")
    wait_until(app, lambda: run.snapshot().episodes_done > 3)
    app.button(key=f"pause-{run.run_id}").click().run()
    wait_until(app, lambda: run.snapshot().status == "paused")
    tweak(app, run.run_id, beta=10.0)
    assert [s.value for s in app.success][0].startswith("Queued β → 10 when the run resumes;")
    app.button(key=f"stop-{run.run_id}").click().run()
    run.join(10)
    app.run()
    snap = run.snapshot()
    assert snap.status == "stopped" and snap.events == () and snap.hyper.beta == 1.0
    assert not app.success
    assert [shown(w.value) for w in app.warning] == [
        "Not applied: the run stopped before its next chunk, so β → 10 never took effect."
    ]


@pytest.mark.parametrize(
    ("fields", "words"),
    [
        (dict(seeds="1001"), "seeds must be a whole number in 1..1,000, got '1001'"),
        (dict(episodes="-5"), "episodes must be a whole number in 1..1,000,000, got '-5'"),
        (dict(episodes="999999999"), "episodes must be a whole number in 1..1,000,000, got '999999999'"),
        (dict(alpha=2.0), "α must be a number in (0, 1], got 2"),  # named as the field is
        (dict(seeds="2.5"), "seeds must be a whole number in 1..1,000, got '2.5'"),
        (dict(seeds="five"), "seeds must be a whole number in 1..1,000, got 'five'"),  # as typed, not "got 0"
        (dict(episodes="1e3x"), "episodes must be a whole number in 1..1,000,000, got '1e3x'"),
        (dict(betas="1e6"), "β must be in [0.001, 10000], got 1e+06"),
        (dict(betas="inf"), "β must be a finite number in [0.001, 10000], got inf"),
        (dict(betas="1, x"), "β 'x' is not a number"),
        (dict(betas="1,,2"), "β '1,,2' has an empty entry between commas"),
        (dict(betas="1;2"), "β '1;2' is not a number: give β values in [0.001, 10000] like 0.1,1,10"),
        (dict(algos=[]), "pick at least one algorithm"),
    ],
)
def test_a_typed_value_is_used_or_refused_in_one_line(app: AppTest, fields: dict, words: str):
    start(app, **fields)
    errors = [shown(e.value) for e in app.error]
    assert len(errors) == 1 and words in errors[0], errors
    assert run_ids(app) == []  # nothing started
    for key, value in fields.items():  # the field still shows what was typed
        assert widget(app, key).value == value


def test_selections_and_captions_follow_the_runs_on_screen(app: AppTest):
    start(app, algos=["q"], episodes=60, speed="max")
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"))
    assert not any("Fig. 3.4" in c.value for c in app.caption)
    app.button(key="preset-Fig. 3.4").click().run()
    wait_until(app, lambda: len(progress_texts(app)) == 3)
    ids = run_ids(app)
    export = next(w for w in app.multiselect if (w.key or "").startswith("export-runs"))
    assert export.value == ids  # the new runs joined the export by default
    pictures = next(w for w in app.multiselect if (w.key or "").startswith("pic-runs"))
    assert pictures.value == ids
    wait_until(app, lambda: any(c.value.startswith("Fig. 3.4") for c in app.caption))
    caption = next(c.value for c in app.caption if c.value.startswith("Fig. 3.4"))
    names = [t.value.split(" · CliffWalking")[0] for t in app.text if "CliffWalking" in t.value]
    first, *preset = names
    assert all(f"{name}:" in caption for name in preset) and f"{first}:" not in caption
    assert len(set(names)) == 3  # two Q-learning runs never share one name
    remove_all(app)
    assert run_ids(app) == [] and not app.get("download_button")


def test_a_preset_caption_says_how_few_episodes_it_averages_while_they_are_few(app: AppTest):
    widget(app, "seeds").set_value("2")
    widget(app, "speed").set_value(5)
    app.run()
    app.button(key="preset-Fig. 3.4").click().run()
    wait_until(app, lambda: any(c.value.startswith("Fig. 3.4") for c in app.caption))
    caption = next(c.value for c in app.caption if c.value.startswith("Fig. 3.4"))
    counts = [int(n) for n in re.findall(r"\(only the (\d+) episodes so far of 1000\)", caption)]
    assert len(counts) == 2 and all(0 < n < 100 for n in counts), caption
    assert "Its runs here measured (still training)" in caption
    remove_all(app)


def remove_all(at: AppTest) -> None:
    """Press Remove all, and confirm it where it asks (it asks while runs train)."""
    at.button(key="remove-all").click().run()
    if any(b.key == "remove-all-yes" for b in at.button):
        at.button(key="remove-all-yes").click().run()


def test_settings_survive_a_visit_to_another_page(app: AppTest):
    widget(app, "algos").set_value(["sarsa"])
    widget(app, "seeds").set_value("7")
    widget(app, "train-smooth").set_value("window")
    app.run()
    app.switch_page("pages/theory.py").run()
    assert not app.exception
    app.switch_page("app.py").run()
    assert widget(app, "algos").value == ["sarsa"]
    assert widget(app, "seeds").value == "7"
    assert widget(app, "train-smooth").value == "window"


def opened_interrupted(db: Path, run_id: str, config: TrainConfig, cut_at: int) -> AppTest:
    """The page opened on a stored run left ``interrupted`` after ``cut_at`` episodes (a server
    restart), by its ``?run=`` link."""
    with RunStore(db) as s:
        saving.train_and_save(config, s, run_id, on_progress=lambda done, _: done < cut_at)
        s.set_status(run_id, "interrupted")
    at = AppTest.from_file(APP, default_timeout=60)
    at.query_params["run"] = [run_id]
    at.run()
    assert not at.exception
    return at


def test_an_interrupted_run_in_the_url_is_offered_to_continue(db: Path):
    at = opened_interrupted(db, "cut", TrainConfig(episodes=100, seeds=2), cut_at=50)  # 50 left at 50/s: 1 s
    assert any("interrupted at episode" in c.value for c in at.caption)
    assert not any("No runs yet" in i.value for i in at.info)
    at.button(key="continue-cut").click().run()
    from ui import state

    run = state.manager().get("cut")
    assert run.throttle == 50.0  # the form's speed, as the button's help says (a run's speed is not stored)
    run.join(60)
    at.run()
    assert progress_texts(at) == ["done · episode 100/100"]


def test_remove_all_clears_stored_rows_too(db: Path):
    at = opened_interrupted(db, "old", TrainConfig(episodes=100, seeds=1), cut_at=30)
    assert any(t.value.endswith("· old") for t in at.text) and not at.button(key="remove-old").disabled
    at.button(key="remove-all").click().run()
    assert not any(t.value.endswith("· old") for t in at.text)
    assert any("No runs yet" in i.value for i in at.info)


def test_the_hard_exact_check_names_no_beta(app: AppTest):
    start(app, algos=["q"], episodes=50, speed="max")
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"))
    assert not any(c.value.startswith("Exact") for c in app.caption)  # closed sections do no work
    app.session_state["open-exact"] = True
    app.run()
    exact = next(c.value for c in app.caption if c.value.startswith("Exact hard solution"))
    assert "β" not in exact.split(":")[0] and "γ = 0.95" in exact


def exact_caption(app: AppTest) -> str:
    app.session_state["open-exact"] = True
    app.run()
    return next(c.value for c in app.caption if c.value.startswith("Exact "))


def test_an_as_printed_run_is_checked_against_the_as_printed_solution_and_the_other_is_said(app: AppTest):
    start(app, algos=["soft"], betas="10", seeds=2, episodes=3000, as_printed=True, speed="max")
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"), timeout=90)
    caption = exact_caption(app)
    assert "as printed (the appendix code: V(goal) = log|A|" in caption
    own, other = (
        float(g)
        for g in re.findall(
            r"= (\d+\.\d+) \(reward units\); against the solution corrected instead: (\d+\.\d+)", caption
        )[0]
    )
    assert own < 0.02 < 0.1 < other  # the whole gap against the corrected solution is the convention
    assert caption.count("the run's 10,000,000-step cap cuts no episode") == 2  # exact and learned: 13 steps


def test_the_exact_check_gives_both_sides_of_the_step_cap(app: AppTest):
    start(app, algos=["soft"], seeds=2, episodes=100, speed="max")  # β = 1: the soft agent wanders
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"))
    caption = exact_caption(app)
    free = re.search(r"Exact soft solution .*?expected return (-[\d,.]+) in ([\d,.]+) steps with no step cap", caption)
    capped = re.search(
        r"with no step cap; within the run's 10,000-step cap, (-[\d,.]+) in ([\d,.]+) steps \((\d+\.\d)% of", caption
    )
    assert free and capped, caption
    number = lambda text: float(text.replace(",", ""))
    assert number(free[2]) > 100_000 and number(capped[2]) < 10_000 and float(capped[3]) > 50


def test_a_world_without_a_grid_offers_a_table_not_grid_pictures(app: AppTest):
    start(app, env="Taxi-v4", algos=["q"], seeds=1, episodes=20, speed="max")
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"))
    options = widget(app, "pic-kind").options
    assert options == ["Q(s, a) table (states × actions)", "state visits"]
    start(app, env="CliffWalking-v1", algos=["q"], seeds=1, episodes=20, speed="max")  # a grid world beside it
    wait_until(app, lambda: len(progress_texts(app)) == 2 and all(t.startswith("done") for t in progress_texts(app)))
    options = widget(app, "pic-kind").options  # what each run is drawn as, both named
    assert options == ["V(s) and π(a|s) arrows (a Q(s, a) table for a world without a grid)", "state visits"]


def test_a_failing_section_shows_one_line_and_the_page_goes_on():
    def script():
        import streamlit as st

        from ui import guard

        with guard.section("The pictures"):
            raise ZeroDivisionError("float division by zero\nsecond line")
        st.text("after")

    at = AppTest.from_function(script).run()
    assert not at.exception
    assert [e.value for e in at.error] == [
        "The pictures could not be shown: ZeroDivisionError (the server's log has the details)"
    ]
    assert at.text[0].value == "after"


def test_another_session_sees_a_run_read_only_and_cannot_stop_it(app: AppTest):
    start(app, algos=["q", "soft"], seeds=1, episodes=100_000, speed=20)
    run = live(app, "soft")  # the owner's second colour: the viewer, listing it alone, draws it so too
    wait_until(app, lambda: run.snapshot().episodes_done > 0)
    other = AppTest.from_file(APP, default_timeout=60)
    other.query_params["run"] = [run.run_id]  # the bare id, as seen in the Run library
    other.run()
    assert not other.exception and len(progress_texts(other)) == 1  # B sees A's run
    assert other.button(key=f"stop-{run.run_id}").disabled and other.button(key=f"pause-{run.run_id}").disabled
    other.session_state["open-tweak"] = True
    other.run()
    assert any("read-only" in i.value for i in other.info)  # nothing to tweak for this session
    assert any(t.value.endswith("read-only") for t in other.text)  # said, not only greyed
    assert other.session_state["_run_colors"][run.run_id] == app.session_state["_run_colors"][run.run_id] == 1
    assert other.button(key=f"remove-{run.run_id}").disabled and other.button(key="remove-all").disabled
    assert run.snapshot().status == "running"
    assert run.run_id in run_ids(app) and not app.button(key=f"remove-{run.run_id}").disabled
    app.button(key=f"stop-{run.run_id}").click().run()
    wait_until(app, lambda: run.snapshot().status == "stopped")


@pytest.mark.parametrize("beta", [0.001, 10_000.0])
def test_any_beta_the_config_accepts_works_in_every_section(app: AppTest, beta: float):
    """β at either end of its range: training, pictures, tweak, edit, watch, exact check, export."""
    start(app, algos=["soft"], betas=f"{beta:g}", seeds=2, episodes=30, speed="max")
    wait_until(app, lambda: progress_texts(app) and progress_texts(app)[0].startswith("done"))
    for section in ("tweak", "edit", "watch", "exact"):
        app.session_state[f"open-{section}"] = True
    app.run()
    assert not app.exception and not app.error, [e.value for e in app.error]
    assert any(c.value.startswith(f"Exact soft solution (β = {beta:g}") for c in app.caption)
    assert len(live_figures(app, "curves")) == 3 and len(live_figures(app, "pictures-v")) == 1
    assert len(app.get("plotly_chart")) >= 2  # the episode, learned and exact
