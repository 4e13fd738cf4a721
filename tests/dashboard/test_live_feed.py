"""The live view's own channel (ui.live_feed) and its canvas charts' spec (rlinf.viz.streaming):
the feed serves a session's runs as they are now, only to the token that session holds, with a
ceiling on how many feeds are kept; the spec aligns runs on one x without inventing points."""

from __future__ import annotations

import asyncio
import json
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from starlette.requests import Request

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.viz import figures, plots
from rlinf.viz.streaming import streaming_curve_spec
from ui import live_feed

CONFIG = TrainConfig(algo="q", env="CliffWalking-v1", episodes=30, seeds=2)
LABEL = '<img src=x onerror="alert(1)"> & *bold*'


def series(name: str, x, mean) -> plots.CurveSeries:
    mean = np.asarray(mean, dtype=np.float64)
    return plots.CurveSeries(name, np.asarray(x, dtype=np.float64), mean, mean - 1, mean + 1, "#112233")


def test_runs_of_different_lengths_share_one_x_with_gaps_not_invented_points():
    spec = streaming_curve_spec(
        [series("long", [0, 1, 2, 3], [1, 2, 3, 4]), series("short", [0, 2], [10, 30])],
        y_title="return",
        x_title="episode",
        band_label="95% CI",
    )
    assert spec["x"] == [0, 1, 2, 3]
    long, short = spec["series"]
    assert long["mean"] == [1, 2, 3, 4] and long["lo"] == [0, 1, 2, 3]
    assert short["mean"] == [10, None, 30, None]  # no point invented where the run has none
    json.dumps(spec, allow_nan=False)  # JSON as the frame reads it: no NaN


def test_symlog_values_and_ticks_are_in_the_axis_units_and_marks_keep_user_text():
    spec = streaming_curve_spec(
        [series(LABEL, [0, 1], [-9999, 9])],
        y_title="return",
        x_title="episode",
        band_label="95% CI",
        symlog_y=True,
        marks=[(np.array([1.0]), [f"{LABEL}: β → 10 at episode 1"], None)],
    )
    assert spec["series"][0]["mean"] == [pytest.approx(-4.0), pytest.approx(1.0)]  # sign·log10(1+|y|)
    values, texts = spec["ticks"]
    assert texts[values.index(0.0)] == "0" and "−1,000" in texts and "−10,000" in texts  # never "-1e+04"
    assert spec["series"][0]["name"] == LABEL  # set as textContent by the frame: shown as typed
    assert spec["marks"] == [{"x": 1.0, "text": f"{LABEL}: β → 10 at episode 1", "color": "grey"}]


def test_the_live_chart_says_what_the_plotly_chart_says():
    """One source of titles, band label, scale and marks for both (figures._curve_parts)."""
    manager = RunManager()
    live = manager.start(CONFIG, label="a")
    live.join(60)
    snap = live.snapshot()
    opts = figures.CurveOptions()
    sources = [figures.CurveSource("a", snap.history, "#112233", snap.events, key=snap.run_id)]
    stream, plotly = figures.streaming_spec(sources, opts), figures.curves_spec(sources, opts)
    assert stream["y_title"] == plotly["layout"]["yaxis"]["title"]["text"]
    assert stream["x_title"] == plotly["layout"]["xaxis"]["title"]["text"]
    assert plotly["layout"]["legend"]["title"]["text"] == f"shaded: {stream['band_label']}"
    assert stream["x"][-1] == snap.history.n - 1


def get(token: str):
    """The feed's route answering ``GET /rlinf/feed`` with the token in its header (its endpoint,
    on an event loop)."""
    headers = [(live_feed.TOKEN_HEADER.lower().encode(), token.encode())]
    scope = {"type": "http", "method": "GET", "path": live_feed.PATH, "headers": headers, "query_string": b""}
    with ThreadPoolExecutor(1) as pool:  # its own event loop: the browser tests' may be running here
        return pool.submit(asyncio.run, live_feed.endpoint(Request(scope))).result()


def feed_of(manager: RunManager, *lives) -> live_feed.Feed:
    palette = {lv.run_id: "#112233" for lv in lives}
    ids = [lv.run_id for lv in lives]
    return live_feed.Feed(ids, manager, palette, figures.CurveOptions(), lambda active: 1.0 if active else None)


def test_a_token_sees_its_own_runs_as_they_are_now_and_nobody_else_does():
    manager = RunManager()
    mine = manager.start(CONFIG, label=LABEL)
    theirs = manager.start(CONFIG, label="theirs")
    a, b = live_feed.new_token(), live_feed.new_token()
    live_feed.publish(a, feed_of(manager, mine))
    live_feed.publish(b, feed_of(manager, theirs))
    mine.join(60)
    theirs.join(60)
    mine.rename(LABEL + " renamed")  # after the page published: the feed says the name it has now
    answer = get(a)
    assert answer.status_code == 200 and answer.headers["cache-control"] == "no-store"
    view = json.loads(answer.body)
    assert [r["id"] for r in view["runs"]] == [mine.run_id]  # not the other session's run
    (line,) = view["runs"]
    assert line["name"] == LABEL + " renamed"  # data, not markup
    assert line["progress"] == "done · episode 30/30" and line["status"] == "done" and line["fraction"] == 1.0
    assert view["every"] is None  # nothing trains: the frame stops asking
    assert [f["kind"] for f in view["figures"]] == ["stream"] * 3
    assert view["figures"][0]["x"][-1] == 29  # the run as it is now, not as it was published
    for token in ("", "nope", a + "x", "x" * 5000):
        assert get(token).status_code == 404
    assert get(a).body == answer.body  # asked again at once: the same answer, not a second build


def test_feeds_have_a_ceiling_and_the_least_recently_used_goes_first(monkeypatch):
    monkeypatch.setattr(live_feed, "MAX_FEEDS", 3)
    manager = RunManager()
    tokens = [live_feed.new_token() for _ in range(4)]
    for token in tokens[:3]:
        live_feed.publish(token, feed_of(manager))
    assert live_feed.answer(tokens[0]) is not None  # read: now the most recently used
    live_feed.publish(tokens[3], feed_of(manager))
    assert live_feed.answer(tokens[1]) is None  # the least recently used was dropped
    assert all(live_feed.answer(t) is not None for t in (tokens[0], tokens[2], tokens[3]))


def test_a_feed_nobody_reads_expires(monkeypatch):
    manager = RunManager()
    token = live_feed.new_token()
    live_feed.publish(token, feed_of(manager))
    monkeypatch.setattr(live_feed, "FEED_TTL_S", -1.0)  # every feed is older than this
    live_feed.publish(live_feed.new_token(), feed_of(manager))
    assert live_feed.answer(token) is None


def test_a_run_the_server_forgot_leaves_the_feed():
    """A feed names runs by id and looks them up at each answer: it never keeps a run alive."""
    manager = RunManager()
    live = manager.start(CONFIG, label="gone")
    token = live_feed.new_token()
    live_feed.publish(token, feed_of(manager, live))
    live.join(60)
    assert [r["id"] for r in json.loads(live_feed.answer(token))["runs"]] == [live.run_id]
    manager.remove(live.run_id, live.token)
    time.sleep(live_feed.MIN_INTERVAL_S)  # past the one answer a feed keeps for fast askers
    assert json.loads(live_feed.answer(token))["runs"] == []


def test_a_run_that_ended_unmeasured_does_not_say_measuring_for_ever():
    from ui.live_feed import run_line

    mgr = RunManager()
    live = mgr.start(TrainConfig(episodes=1_000_000, seeds=1), throttle=1)
    assert "measuring speed…" in run_line(live.snapshot(), "q", "#000")["detail"]
    live.stop()
    live.join(30)
    snap = live.snapshot()
    assert snap.status == "stopped" and snap.steps_per_s is None
    assert run_line(snap, "q", "#000")["detail"].startswith("speed not measured ·")
