"""Identities cost nothing to mint, so a client address has its share too: two browsers at one
address get one share between them, and the refusal says which cap binds. Real RunManager, real
training (throttled so the runs stay running while the test looks)."""

from __future__ import annotations

import pytest

from rlinf.core.config import TrainConfig
from rlinf.live import CapacityError, RunManager

SLOW = TrainConfig(episodes=100_000, seeds=1)


@pytest.fixture
def manager():
    mgr = RunManager(max_active=8, max_per_session=4, max_per_address=4)
    yield mgr
    mgr.stop_all()


def test_two_minted_identities_from_one_address_get_one_share(manager: RunManager) -> None:
    first = [manager.start(SLOW, throttle=5, owner="minted-1", address="10.0.0.7") for _ in range(2)]
    tokens = [r.token for r in first]
    second = [manager.start(SLOW, throttle=5, owner="minted-2", address="10.0.0.7") for _ in range(2)]
    with pytest.raises(CapacityError, match=r"your address \(10\.0\.0\.7\) already trains 4 runs or jobs"):
        manager.start(SLOW, throttle=5, owner="minted-3", address="10.0.0.7")
    with pytest.raises(CapacityError, match="your address"):
        manager.take_slot("β sweep", session=tokens, address="10.0.0.7")  # jobs count too
    assert manager.free_and_why([], "10.0.0.7") == (0, "one address (10.0.0.7) trains at most 4 at once")
    classmate = manager.start(SLOW, throttle=5, owner="classmate", address="10.0.0.8")  # another address
    assert classmate.status == "running"
    assert manager.free_slots([classmate.token], "10.0.0.8") == 3  # the server's 3 left, within its share
    second[0].stop()
    second[0].join(10)
    assert manager.free_slots([], "10.0.0.7") == 1


def test_the_session_share_still_binds_first_and_says_so(manager: RunManager) -> None:
    runs = [manager.start(SLOW, throttle=5, owner="b", address="10.0.0.9") for _ in range(3)]
    tokens = [r.token for r in runs]
    slot = manager.take_slot("fit", session=tokens, address="10.0.0.9")
    with pytest.raises(CapacityError, match="this session already trains 4"):
        manager.start(SLOW, throttle=5, session=tokens + [slot.token], owner="b", address="10.0.0.9")
    slot.release()
    assert manager.free_slots(tokens, "10.0.0.9") == 1
