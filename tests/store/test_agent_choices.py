"""The Play page's Stored agent list: this browser's runs first by label, the rest as shared
runs by label, never a bare id."""

from __future__ import annotations

from datetime import datetime

from rlinf.store.agent_choices import SHARED, agent_choices
from rlinf.store.runstore import RunRecord


def record(run_id: str, label: str, env: str = "CliffWalking-v1", second: int = 0) -> RunRecord:
    when = datetime(2026, 12, 24, 20, 0, second)
    config = {"env": env, "algo": "q", "seeds": 1, "seed": 0, "episodes": 10}
    return RunRecord(run_id, label, config, "done", None, 10, when, when)


def test_own_runs_first_by_label_then_shared_runs_never_a_bare_id():
    records = [
        record("q-a", "Zed"),
        record("q-b", "Q-learning"),
        record("q-c", "Alpha"),
        record("q-d", "Taxi run", env="Taxi-v3"),
    ]
    shown = agent_choices(records, "CliffWalking-v1", mine={"q-b", "q-a"})
    assert list(shown) == ["q-b", "q-a", "q-c"]  # mine (by label), then the others; other worlds left out
    assert shown["q-b"] == "Q-learning" and shown["q-c"] == f"{SHARED} · Alpha"
    assert not any(run_id in text for run_id, text in shown.items())


def test_two_runs_of_one_label_are_told_apart():
    shown = agent_choices(
        [record("a", "Q-learning", second=1), record("b", "Q-learning", second=2)], "CliffWalking-v1", {"a", "b"}
    )
    assert len(set(shown.values())) == 2 and all(v.startswith("Q-learning (") for v in shown.values())
