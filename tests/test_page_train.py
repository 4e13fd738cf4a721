"""The main page headless (AppTest): start runs, tick, see progress and figures change, tweak
β on a running run, stop it, and find the download buttons."""

from __future__ import annotations

import base64
import json
import time
from pathlib import Path

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

APP = str(Path(__file__).resolve().parents[1] / "app.py")


@pytest.fixture()
def app(tmp_path, monkeypatch) -> AppTest:
    monkeypatch.setenv("RLINF_DB", str(tmp_path / "runs.sqlite"))
    at = AppTest.from_file(APP, default_timeout=60)
    at.run()
    assert not at.exception
    return at


def progress_texts(at: AppTest) -> list[str]:
    return [p.proto.text for p in at.get("progress")]


def decoded(values) -> np.ndarray:
    """A plotly array from a chart spec: a plain list, or plotly's base64 typed-array form."""
    if isinstance(values, dict):
        return np.frombuffer(base64.b64decode(values["bdata"]), dtype=values["dtype"])
    return np.asarray(values, dtype=np.float64)


def curve_end(at: AppTest) -> float:
    """The last episode drawn on the return chart, read from the chart's spec."""
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    return max(float(np.nanmax(decoded(t["x"]))) for t in spec["data"] if "x" in t)


def wait_until(at: AppTest, predicate, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        at.run()  # one run_every tick
        assert not at.exception, at.exception
        if predicate():
            return
        time.sleep(0.3)
    raise AssertionError(f"condition not met; progress {progress_texts(at)}")


def test_start_tick_tweak_stop_download(app: AppTest):
    app.sidebar.number_input(key="episodes").set_value(3000)
    app.sidebar.radio(key="speed").set_value("throttled").run()
    app.sidebar.slider(key="throttle").set_value(50)
    app.sidebar.button(key="start").click().run()
    assert not app.exception
    assert not app.error
    wait_until(app, lambda: len(progress_texts(app)) == 2 and all("running" in t for t in progress_texts(app)))
    first = curve_end(app)
    wait_until(app, lambda: curve_end(app) > first)

    # β on the running soft run, applied from its next chunk and recorded as an event.
    soft_id = next(i for i in app.query_params["run"] if i.startswith("soft"))
    app.selectbox(key="tweak-run").set_value(soft_id)
    app.run()
    app.number_input(key="tweak-beta").set_value(7.0)
    app.button(key="tweak-apply").click().run()
    assert not app.exception
    assert any("Applied" in s.value for s in app.success)

    from ui import state

    live = state.manager().get(soft_id)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not any(e["param"] == "beta" for e in live.snapshot().events):
        time.sleep(0.2)
    snap = live.snapshot()
    changed = [e for e in snap.events if e["param"] == "beta"]
    assert changed and changed[0]["value"] == 7.0
    wait_until(app, lambda: live.snapshot().episodes_done > changed[0]["episode"])
    snap = live.snapshot()
    assert snap.history.beta[changed[0]["episode"]] == 7.0
    assert snap.history.beta[0] == 1.0

    for key in [b.key for b in app.button if (b.key or "").startswith("stop-") and not b.disabled]:
        app.button(key=key).click().run()
    wait_until(app, lambda: all(t.startswith(("stopped", "done")) for t in progress_texts(app)))
    labels = [b.label for b in app.get("download_button")]
    assert labels == ["Download episodes CSV", "Download Q-table CSV"]


def test_bad_input_shows_error_and_keeps_runs(app: AppTest):
    app.sidebar.multiselect(key="algos").set_value(["soft"])
    app.sidebar.text_input(key="betas").set_value("1, x")
    app.sidebar.button(key="start").click().run()
    assert not app.exception
    assert any("β values must be numbers" in e.value for e in app.error)
    app.sidebar.text_input(key="betas").set_value("-1")
    app.sidebar.button(key="start").click().run()
    assert any("beta must be > 0" in e.value for e in app.error)
    assert app.query_params.get("run", []) == []
