"""Stopping the server the usual way (SIGTERM, as Ctrl-C or a service manager does) while runs
train: each run stops at a chunk boundary, is saved and left ``interrupted``, and continues
after the restart exactly as if it had never stopped."""

from __future__ import annotations

import re
import signal
import time
from pathlib import Path

import numpy as np
from playwright.sync_api import Page, expect

from harness.server import Server
from rlinf.core.config import TrainConfig
from rlinf.core.training import train
from rlinf.live import RunManager
from rlinf.store import saving, transfer
from rlinf.store.export import EPISODE_COLUMNS, to_csv_text
from rlinf.store.runstore import RunStore

# Soft Q at β = 1 wanders up to the step cap: minutes of training, so it is surely mid-run.
CONFIG = TrainConfig(algo="soft", beta=1.0, episodes=100_000, seeds=2, max_steps=2000)
RUNS = ("alpha-run", "beta-run")


def wait_until(condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def test_sigterm_leaves_training_runs_interrupted_and_continuable(page: Page, tmp_path: Path) -> None:
    db = tmp_path / "runs.sqlite"
    with RunStore(db) as store:
        for run_id in RUNS:  # stored, stopped after one chunk: the library page can continue them
            saving.train_and_save(CONFIG, store, run_id, on_progress=lambda done, total: False)
    srv = Server(db, as_user=True).start()
    port, server = srv.port, srv.proc
    try:
        page.goto(f"http://127.0.0.1:{port}/library")
        picker = page.get_by_role("combobox", name="Selected runs")
        for run_id in RUNS:
            picker.fill(run_id)
            page.get_by_role("option", name=re.compile(rf"· {re.escape(run_id)}$")).click()  # label · id
        page.keyboard.press("Escape")
        button = page.locator(".st-key-lib-continue [data-testid='stTooltipIcon'] button")
        expect(button).to_have_text("Continue 2 interrupted/stopped/failed run(s)")
        button.click()
        with RunStore(db) as store:  # both train in the server, chunk after chunk
            wait_until(lambda: all(store.get_run(r).episodes_done >= 300 for r in RUNS))
            assert {store.get_run(r).status for r in RUNS} == {"running"}
        server.send_signal(signal.SIGTERM)
        assert server.wait(30) is not None
    finally:
        if server.poll() is None:
            server.kill()

    with RunStore(db) as store:
        assert store.mark_interrupted() == []  # nothing left for the next start to repair
        for run_id in RUNS:
            record = store.get_run(run_id)
            assert (record.status, record.error) == ("interrupted", None), record
            rows = store.episodes([run_id])
            assert len(rows["seed"]) == record.episodes_done * CONFIG.seeds  # whole chunks only
            assert store.load_state(run_id).episodes_done == record.episodes_done
        cut = store.get_run(RUNS[0]).episodes_done
        live = RunManager(store=store).continue_run(RUNS[0])  # after the restart
        wait_until(lambda: live.snapshot().episodes_done >= cut + 200)
        live.stop()
        live.join(30)
        done = store.get_run(RUNS[0]).episodes_done
        assert store.get_run(RUNS[0]).status == "stopped" and done >= cut + 200
        reference = train(CONFIG, run_id=RUNS[0], on_progress=lambda episodes, _: episodes < done)
        ours = transfer.episodes_csv(store, [RUNS[0]])
        expected = to_csv_text(EPISODE_COLUMNS, reference.episode_table())
        # the reference may have trained past ``done`` (its chunks are 50 episodes): compare seed by seed
        ours_rows, expected_rows = ours.splitlines()[1:], expected.splitlines()[1:]
        per_seed = np.array_split(np.array(expected_rows, dtype=object), CONFIG.seeds)
        assert ours_rows == [row for seed_rows in per_seed for row in seed_rows[:done]]
