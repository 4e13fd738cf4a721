"""A closed tab's runs give their slots to a session that asks far sooner than the idle timeout,
and a full server says when a slot frees."""

from __future__ import annotations

import time

import pytest

from rlinf.core.config import TrainConfig
from rlinf.live import CapacityError, RunManager
from rlinf.live import manager as live_manager
from rlinf.live.timing import RELEASED_WARNING

SLOW = TrainConfig(algo="q", seeds=1, episodes=100_000, max_steps=200)


def test_runs_nobody_looks_at_give_their_slots_to_a_new_session() -> None:
    manager = RunManager(max_active=2, max_per_session=1, idle_timeout=600.0, release_after=1.0)
    a = manager.start(SLOW, throttle=20)  # two sessions start a run each and close their tabs
    b = manager.start(SLOW, throttle=20)
    try:
        time.sleep(1.5)  # nobody looks at a or b
        assert manager.free_slots(["c"]) == 1
        c = manager.start(SLOW, throttle=20, session=["c"])
        a.join(10)
        assert a.snapshot().status == "stopped" and a.snapshot().warning == RELEASED_WARNING
        assert b.snapshot().status == "running" and c.snapshot().status == "running"
    finally:
        manager.stop_all()


def test_a_full_server_of_watched_runs_says_no_slot_frees_by_itself() -> None:
    manager = RunManager(max_active=1, idle_timeout=600.0, release_after=1.0)
    a = manager.start(SLOW, throttle=20)
    try:
        for _ in range(4):
            time.sleep(0.5)
            a.snapshot()  # its tab is open: it looks every second
        with pytest.raises(CapacityError, match="every run training now is being watched"):
            manager.start(SLOW, throttle=20, session=["c"])
        assert a.snapshot().status == "running"
    finally:
        manager.stop_all()


def test_a_full_server_says_when_a_run_nobody_watches_frees_its_slot(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(live_manager, "WATCHED_S", 0.5)  # unseen this long, a run counts as unwatched (5 s by default)
    manager = RunManager(max_active=1, idle_timeout=600.0, release_after=30.0)
    manager.start(SLOW, throttle=20)
    try:
        time.sleep(1.0)  # nobody looks at it (its tab is gone) for longer than a watched run goes unseen
        with pytest.raises(CapacityError, match=r"a slot frees in 2[0-9] s at the latest"):
            manager.start(SLOW, throttle=20, session=["c"])
    finally:
        manager.stop_all()
