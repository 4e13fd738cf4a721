"""A component value Python's JSON decoder refuses, sent by a crafted websocket client, leaves its
session working (ui.widget_json): Streamlit decodes widget JSON before any page code runs, and
such a value used to raise there on that message and on every later one until the client
reconnected. Now the next messages draw the page without an error, and the Play grid's next
episode is kept."""

from __future__ import annotations

import json

import pytest
from streamlit.proto.WidgetStates_pb2 import WidgetState

from harness.server import Server
from harness.ws_session import WsSession

UNDECODABLE = {
    "5000-digit integer": '{"episodes": [' + "9" * 5000 + "]}",  # over Python's 4,300-digit limit
    "broken JSON": '{"episodes": [',
    "deep nesting": "[" * 100_000 + "]" * 100_000,  # past the recursion limit
}
GRID = "ui.play_grid.play_grid"
FIGURES = "ui.live_figures.live_figures"
PATH = [[36, 0, -1, 24], *([24 + i, 1, -1, 25 + i] for i in range(11)), [35, 2, -1, 47]]
"""Up from the start, right along the row above the cliff, down into the goal."""


def _value(component: str, text: str) -> WidgetState:
    return WidgetState(id=component, json_value=text)


@pytest.mark.parametrize("bad", UNDECODABLE)
def test_an_undecodable_grid_value_leaves_the_session_working(shared_server: Server, bad: str) -> None:
    with WsSession(shared_server.url) as session:
        grid = session.run("play").components[GRID][0]
        refused = session.run("play", [_value(grid, UNDECODABLE[bad])])
        assert refused.errors == [] and GRID in refused.components
        later = session.run("play")
        assert later.errors == [] and GRID in later.components
        episode = {"episodes": [{"id": f"ok-{len(bad)}", "steps": PATH, "cut": False}]}
        kept = session.run("play", [_value(grid, json.dumps(episode))])
        assert kept.errors == [] and any(t.startswith("Kept episode 0 in set") for t in kept.texts), kept


def test_an_undecodable_live_figures_value_leaves_the_train_page_working(shared_server: Server) -> None:
    with WsSession(shared_server.url) as session:
        frame = session.run("").components[FIGURES][0]
        refused = session.run("", [_value(frame, "1" * 5000)])
        assert refused.errors == [] and FIGURES in refused.components
        later = session.run("")
        assert later.errors == [] and FIGURES in later.components
