"""The operator stops anything: `rlinf runs stop ID` / `--all`, from a shell on the server, stops
the live runs of a running dashboard through the run store. Real RunManager and real SQLite
store in this process (the dashboard), the command line in another process (the shell)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rlinf.cli import main
from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.live.stop_watch import OPERATOR_WARNING
from rlinf.store import stops
from rlinf.store.runstore import RunStore

HUGE = TrainConfig(episodes=1_000_000, seeds=1)
"""≈ 5.5 h at 50 episodes/s: the run an operator must be able to stop."""


@pytest.fixture
def dashboard(db: Path):
    store = RunStore(db)
    mgr = RunManager(store=store)
    yield mgr
    mgr.stop_all()
    store.close()


def _shell(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RLINF_DB": os.environ["RLINF_DB"]}
    return subprocess.run(
        [sys.executable, "-m", "rlinf", "runs", "stop", *args], capture_output=True, text=True, env=env, timeout=120
    )


def _saved(live, store: RunStore) -> None:
    """Wait (bounded) until the run is in the store, as a dashboard's run is after its first chunk."""
    for _ in range(200):
        if live.in_store:
            return
        live.join(0.05)
    raise AssertionError("the run never reached the store")


def test_runs_stop_stops_a_dashboards_run_through_the_store(dashboard: RunManager) -> None:
    runaway = dashboard.start(HUGE, throttle=50, owner="someone")
    other = dashboard.start(HUGE, throttle=50, owner="someone-else")
    _saved(runaway, dashboard.store)
    done = _shell(runaway.run_id, "--wait", "10")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"stopped 1 run(s): {runaway.run_id}"
    snap = runaway.snapshot()
    assert snap.status == "stopped" and snap.warning == OPERATOR_WARNING
    assert dashboard.store.get_run(runaway.run_id).status == "stopped"
    assert other.status == "running" and stops.pending(dashboard.store) == []


def test_runs_stop_all_stops_every_live_run_paused_ones_too(dashboard: RunManager) -> None:
    runs = [dashboard.start(HUGE, throttle=20, owner=f"b{i}") for i in range(3)]
    runs[1].pause()
    for live in runs:
        _saved(live, dashboard.store)
    done = _shell("--all")
    assert done.returncode == 0, done.stderr
    assert sorted(done.stdout.strip().split(": ")[1].split(", ")) == sorted(r.run_id for r in runs)
    assert [r.status for r in runs] == ["stopped"] * 3
    assert _shell("--all").stdout.strip() == "no run is training in a live dashboard"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["runs", "stop", "no-such-run"], "no run 'no-such-run'"),
        (["runs", "stop", "a\nb"], "is not a plain name"),
        (["runs", "stop"], "name the runs to stop, or --all"),
        (["runs", "stop", "--all", "--wait", "-1"], "--wait must be in 0..600"),
    ],
)
def test_bad_stop_requests_exit_2_in_one_line(dashboard, capsys, argv, message) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_finished_run_is_not_stopped_again(dashboard: RunManager, capsys) -> None:
    live = dashboard.start(TrainConfig(episodes=5, seeds=1), owner="x")
    live.join(60)
    assert main(["runs", "stop", live.run_id]) == 2
    assert "is done, not training in a live dashboard" in capsys.readouterr().err
