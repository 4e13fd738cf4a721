"""Minted identities cannot fill the demonstration store for everyone: a set exists only once
its first episode passed the checks, and one client address has its own ceilings whatever
cookies it shows. Real SQLite, the real CliffWalking world, the store's default ceilings."""

from __future__ import annotations

import sqlite3

import pytest

from rlinf.core import demos
from rlinf.core.demos import DemoError
from rlinf.store import demos as store_demos
from rlinf.store.demos import DemoLimit, DemoStore
from rlinf.store.runstore import RunStore

PATH = [[36, 0, -1, 24]] + [[24 + i, 1, -1, 25 + i] for i in range(11)] + [[35, 2, -1, 47]]


@pytest.fixture
def store(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as runs:
        yield DemoStore(runs)


def test_a_refused_first_episode_leaves_no_empty_set(store: DemoStore, cliff_mdp) -> None:
    for bad in ([[36, 0, -1, 25]], [[24, 0, -1, 12]], [[36, 4, -1, 24]]):
        with pytest.raises(DemoError):
            store.start_set("alice", cliff_mdp, demos.from_steps(bad), address="a1")
    assert store.list_sets(None, everyone=True) == []
    demo_id = store.start_set("alice", cliff_mdp, demos.from_steps(PATH), address="a1")
    (record,) = store.list_sets("alice")
    assert (record.demo_id, record.episodes, record.steps) == (demo_id, 1, len(PATH))


def test_a_flood_of_minted_identities_from_one_address_stops_at_its_ceiling(store: DemoStore, cliff_mdp) -> None:
    made, refusal = 0, None
    for identity in range(store_demos.MAX_DEMOS):  # as many cookies as the store keeps sets
        try:
            store.start_set(f"minted-{identity}", cliff_mdp, demos.from_steps(PATH), address="flooder")
            made += 1
        except DemoLimit as exc:
            refusal = str(exc)
            break
    assert made == store_demos.MAX_DEMOS_PER_ADDRESS < store_demos.MAX_DEMOS
    assert refusal is not None and "the most one address may" in refusal
    honest = store.start_set("honest", cliff_mdp, demos.from_steps(PATH), address="classmate")
    assert [r.demo_id for r in store.list_sets("honest")] == [honest]


def test_one_address_has_a_step_ceiling_too(store: DemoStore, cliff_mdp, monkeypatch) -> None:
    monkeypatch.setattr(store_demos, "MAX_DEMO_STEPS_PER_ADDRESS", 2 * len(PATH))
    a = store.start_set("alice", cliff_mdp, demos.from_steps(PATH), address="a1")
    store.append_episode(a, "alice", cliff_mdp, demos.from_steps(PATH), address="a1")
    with pytest.raises(DemoLimit, match="one address keeps at most 26"):
        store.start_set("bob", cliff_mdp, demos.from_steps(PATH), address="a1")
    assert len(store.list_sets(None, everyone=True)) == 1  # the refused set was not made
    store.start_set("carol", cliff_mdp, demos.from_steps(PATH), address="a2")


def test_a_store_made_before_the_address_column_gains_it(tmp_path, cliff_mdp) -> None:
    db = tmp_path / "old.sqlite"
    with RunStore(db):
        pass
    with sqlite3.connect(db) as conn:  # the demos table as the previous version made it
        conn.execute(
            "CREATE TABLE demos (demo_id TEXT PRIMARY KEY NOT NULL, env TEXT NOT NULL, owner TEXT, "
            "created REAL NOT NULL, updated REAL NOT NULL)"
        )
        conn.execute("INSERT INTO demos VALUES ('old', 'CliffWalking-v1', 'x', 0, 0)")
    with RunStore(db) as runs:
        store = DemoStore(runs)
        store.start_set("alice", cliff_mdp, demos.from_steps(PATH), address="a1")
        assert {r.demo_id for r in store.list_sets(None, everyone=True)} >= {"old"}
