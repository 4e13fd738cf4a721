"""A run's change events: one typed record, stored as the rows stores have always held."""

from __future__ import annotations

import contextlib
import json
import sqlite3
from dataclasses import FrozenInstanceError
from pathlib import Path

import numpy as np
import pytest

from rlinf.core.envs import CellEdit
from rlinf.core.events import EDIT, Event, trail
from rlinf.store.runstore import RunStore

CONFIG = {"env": "CliffWalking-v1", "algo": "soft", "seeds": 1, "seed": 0, "episodes": 100, "beta": 1.0}
WALL = CellEdit(state=25, kind="wall")
PIT = CellEdit(state=26, kind="reward", reward=-10.0)


def save(store: RunStore, run_id: str, events: list[Event]) -> None:
    store.create_run(run_id, CONFIG)
    state = {"q": np.zeros((1, 48, 4)), "rng": np.zeros((1, 4), np.uint64), "visits": np.zeros((1, 48), np.int64)}
    store.append_chunk(run_id, {}, **state, episodes_done=0, events=events)


def stored_rows(path: Path, run_id: str) -> list[tuple]:
    with contextlib.closing(sqlite3.connect(path)) as conn:
        sql = "SELECT episode, param, value, typeof(value) FROM events WHERE run_id = ? ORDER BY rowid"
        return conn.execute(sql, (run_id,)).fetchall()


def test_events_round_trip_through_the_store_as_the_rows_of_before(tmp_path: Path) -> None:
    events = [Event.tweak(3, "beta", np.float64(10)), Event.edit(7, WALL), Event.tweak(7, "epsilon", 0.05)]
    events.append(Event.edit(9, PIT))
    path = tmp_path / "runs.sqlite"
    with RunStore(path) as store:
        save(store, "r", events)
        back = store.events("r")
    assert back == events and all(type(e.value) in (float, str) for e in back)
    # the columns the dict events wrote: a real for a tweak, the edit's asdict as JSON text
    assert stored_rows(path, "r") == [
        (3, "beta", 10.0, "real"),
        (7, "edit", '{"state": 25, "kind": "wall", "reward": null}', "text"),
        (7, "epsilon", 0.05, "real"),
        (9, "edit", '{"state": 26, "kind": "reward", "reward": -10.0}', "text"),
    ]
    assert [e.cell_edit() for e in back if e.is_edit] == [WALL, PIT]
    assert [e.row() for e in back] == [r[:3] for r in stored_rows(path, "r")]


def test_a_store_written_before_the_dataclass_reads_as_events(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    with RunStore(path) as store:
        save(store, "old", [])
    with contextlib.closing(sqlite3.connect(path)) as conn, conn:  # what the dict-based writer inserted
        rows = [("old", 5, "alpha", 0.3), ("old", 5, "edit", json.dumps({"state": 25, "kind": "wall", "reward": None}))]
        conn.executemany("INSERT INTO events VALUES (?, ?, ?, ?)", rows)
    with RunStore(path) as store:
        assert store.events("old") == [Event(5, "alpha", 0.3), Event(5, EDIT, Event.edit(0, WALL).value)]
        assert store.events("old")[1].cell_edit() == WALL


@pytest.mark.parametrize(
    "episode, param, value",
    [(1.5, "beta", 1.0), (True, "beta", 1.0), (1, None, 1.0), (1, "beta", None), (1, "beta", [1.0]), (1, "beta", True)],
)
def test_a_malformed_event_is_refused_before_anything_is_stored(tmp_path: Path, episode, param, value) -> None:
    with pytest.raises(ValueError, match="an event"):
        Event(episode, param, value)


def test_an_event_is_frozen_and_trails_follow_its_values() -> None:
    event = Event.tweak(np.int64(4), "beta", 2)
    assert (event.episode, type(event.episode), event.value, type(event.value)) == (4, int, 2.0, float)
    with pytest.raises(FrozenInstanceError):
        event.value = 3.0  # type: ignore[misc]
    changes = [Event.tweak(1, "beta", 2), Event.tweak(2, "beta", 2), Event.edit(3, WALL), Event.tweak(4, "beta", 5)]
    assert trail(changes, "beta", [1.0]) == [1.0, 2.0, 5.0] and trail(changes, "alpha", []) == []
