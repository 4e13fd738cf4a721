"""`rlinf runs continue` on a run a live dashboard lists as a browser's own refuses in one line
(it would take the run over, README), and continues it once that browser let it go."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.store import browsers
from rlinf.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[2]


def cli(db: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RLINF_DB": str(db)}
    return subprocess.run(
        [sys.executable, "-m", "rlinf", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )


@pytest.mark.slow
def test_runs_continue_leaves_a_browsers_listed_run_alone_until_it_is_let_go(tmp_path: Path):
    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    dashboard = RunManager(store=store)  # this process plays the live dashboard
    live = dashboard.start(TrainConfig(episodes=20_000, seeds=1), throttle=200, owner="b" * 32)
    live.stop()
    live.join(30)
    done = store.get_run(live.run_id).episodes_done
    assert store.get_run(live.run_id).status == "stopped" and browsers.browser_of(store, live.run_id) == "b" * 32

    refused = cli(db, "runs", "continue", live.run_id)
    assert refused.returncode == 2 and refused.stdout == ""
    (line,) = refused.stderr.strip().splitlines()
    assert line.startswith(f"rlinf runs: error: run '{live.run_id}' belongs to the session that started it")
    assert line.endswith("continue it from that browser's Train page or Run library")
    assert store.get_run(live.run_id).episodes_done == done and store.get_run(live.run_id).status == "stopped"

    browsers.forget(store, [live.run_id])  # the browser removed it from its page
    store.set_status(live.run_id, "stopped")
    ok = cli(db, "runs", "continue", live.run_id)
    assert ok.returncode == 0, ok.stderr
    assert store.get_run(live.run_id).status == "done" and store.get_run(live.run_id).episodes_done == 20_000
