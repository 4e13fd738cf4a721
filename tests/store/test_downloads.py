"""One row cap for every download on every page, stated on the button, and files built on click
a batch at a time into a temporary file (rlinf.store.downloads, ui.downloads)."""

from __future__ import annotations

import io
import time
from pathlib import Path

import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.store import downloads as files
from rlinf.store.export import EPISODE_COLUMNS, Q_COLUMNS, concat, to_csv_text
from ui import downloads

ROOT = Path(__file__).resolve().parents[2]


def finished(manager: RunManager, config: TrainConfig):
    live = manager.start(config)
    live.join(60)
    assert live.snapshot().status == "done"
    return live


def test_the_train_page_states_the_cap_and_disables_a_download_over_it(
    db: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.multiselect(key="algos").set_value(["q"])
    at.text_input(key="seeds").set_value("2")
    at.text_input(key="episodes").set_value("100")
    at.select_slider(key="speed").set_value("max")
    at.button(key="start").click().run()
    deadline = time.monotonic() + 60
    while not any(t.value == "done" for t in at.text):  # the run table's status cell (st.text)
        assert time.monotonic() < deadline, [t.value for t in at.text]
        time.sleep(0.3)
        at.run()
    buttons = {b.label: b.proto for b in at.get("download_button")}
    episodes = buttons["Download episodes CSV"]
    assert "200 rows" in episodes.help and f"limited to {files.MAX_ROWS:,} rows" in episodes.help
    assert not episodes.disabled
    monkeypatch.setattr(files, "MAX_ROWS", 150)  # the same two runs' rows are now over the cap
    at.run()
    buttons = {b.label: b.proto for b in at.get("download_button")}
    for label in ("Download episodes CSV", "Download episodes Parquet"):
        assert buttons[label].disabled and "limited to 150 rows" in buttons[label].help
        assert "runs export" in buttons[label].help


def test_a_live_download_is_the_csv_contract_and_refuses_rows_over_the_cap(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    manager = RunManager(max_active=4)
    lives = [
        finished(manager, TrainConfig(algo="q", seeds=3, episodes=40, max_steps=200)),
        finished(manager, TrainConfig(algo="soft", beta=3.0, seeds=2, episodes=30, max_steps=200)),
    ]
    made = downloads.live_episodes(lives)()
    assert isinstance(made, io.BufferedReader)  # a file on disk, not a string in memory
    tables = [r.snapshot().episode_table() for r in lives]
    assert made.read() == to_csv_text(EPISODE_COLUMNS, concat(tables, EPISODE_COLUMNS)).encode()
    q = downloads.live_q_tables(lives)().read().decode()
    assert q.splitlines()[0] == ",".join(Q_COLUMNS) and len(q.splitlines()) == 1 + 5 * 48 * 4
    parquet = pd.read_parquet(downloads.live_episodes(lives, files.parquet_file)())
    assert list(parquet.columns) == list(EPISODE_COLUMNS) and len(parquet) == 3 * 40 + 2 * 30
    monkeypatch.setattr(files, "MAX_ROWS", 3 * 40 + 2 * 30 - 1)
    for build in (downloads.live_episodes(lives), downloads.live_episodes(lives, files.parquet_file)):
        with pytest.raises(files.DownloadTooLarge, match="limited to 179 rows"):
            build()


def test_a_multigoal_download_is_built_on_click_not_on_every_page_run(
    db: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rlinf.study import goals

    built = []
    real = goals.GoalsResult.table
    monkeypatch.setattr(goals.GoalsResult, "table", lambda self: built.append(1) or real(self))
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=120)
    at.run()
    at.switch_page("pages/multigoal.py")
    at.run()
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(50)
    at.number_input(key="mg-rollouts").set_value(20)
    at.button(key="mg-run").click().run()
    assert not at.exception, at.exception
    at.run()
    at.run()
    assert built == []  # three page runs with a result on screen, no rollouts CSV built
    labels = {b.label: b.proto for b in at.get("download_button")}
    assert "80 rows" in labels["Download rollouts CSV"].help  # 2 agents x 2 seeds x 20 rollouts
    assert f"limited to {files.MAX_ROWS:,} rows" in labels["Download per-seed CSV"].help


def test_every_page_download_states_the_one_cap(db: Path) -> None:
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=120)
    at.run()
    at.switch_page("pages/beta_sweep.py")
    at.run()
    at.text_input(key="sweep-betas").set_value("1,10")
    at.number_input(key="sweep-seeds").set_value(1)
    at.number_input(key="sweep-episodes").set_value(20)
    at.button(key="sweep-run").click().run()
    assert not at.exception, at.exception
    (sweep,) = [b.proto for b in at.get("download_button")]
    assert "3 rows" in sweep.help and f"limited to {files.MAX_ROWS:,} rows" in sweep.help
