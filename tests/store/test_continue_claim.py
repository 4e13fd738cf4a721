"""Two continues of one stored run: exactly one trains (the store claims the run in one
conditional UPDATE), and a continue that saved nothing never says it did."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.store import saving
from rlinf.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[2]
CONFIG = TrainConfig(algo="q", seeds=2, episodes=100, max_steps=200)


def stopped_half_way(store: RunStore, run_id: str) -> None:
    """A stored run stopped after 50 of its 100 episodes (continuable)."""
    saving.train_and_save(CONFIG, store, run_id, on_progress=lambda done, _: done < 50)
    assert store.get_run(run_id).status == "stopped"


def test_two_continues_at_once_train_once(db: Path) -> None:
    for attempt in range(4):
        run_id = f"twice-{attempt}"
        with RunStore(db) as store:
            stopped_half_way(store, run_id)
        managers = [RunManager(store=RunStore(db)) for _ in range(2)]
        gate = threading.Barrier(2)
        outcomes: list[object] = [None, None]

        def go(k: int) -> None:
            gate.wait()
            try:
                outcomes[k] = managers[k].continue_run(run_id)
            except ValueError as exc:
                outcomes[k] = exc

        threads = [threading.Thread(target=go, args=(k,)) for k in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        trained = [o for o in outcomes if not isinstance(o, Exception)]
        refused = [o for o in outcomes if isinstance(o, Exception)]
        assert len(trained) == 1 and len(refused) == 1, outcomes
        assert "\n" not in str(refused[0]) and run_id in str(refused[0])
        trained[0].join(60)
        with RunStore(db) as store:
            assert store.get_run(run_id).status == "done"
            assert len(store.episodes([run_id])["seed"]) == CONFIG.seeds * CONFIG.episodes


def test_a_continue_whose_rows_were_not_saved_does_not_say_saved(db: Path, tmp_path: Path) -> None:
    with RunStore(db) as store:
        stopped_half_way(store, "clash")
    with sqlite3.connect(db) as conn:  # a row another writer stored first: the continue's last chunk clashes
        conn.execute("INSERT INTO episodes VALUES ('clash', 0, 99, -13.0, 13, 0, 0.1, NULL, 0.8, 0.95, 0.0, 0)")
    proc = subprocess.run(
        [sys.executable, "-m", "rlinf", "runs", "continue", "clash"],
        cwd=ROOT,
        env={**os.environ, "RLINF_DB": str(db)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "saved to the run store" not in proc.stdout, proc.stdout
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not saved to the run store" in lines[0], proc.stderr
