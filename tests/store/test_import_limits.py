"""An import's rows and runs are limited per import, per session and in total, before anything
is written: a file's size bounds nothing (a few hundred kB of Parquet hold millions of rows)."""

from __future__ import annotations

from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from harness.crafted import row_heavy_parquet
from rlinf.core.config import TrainConfig
from rlinf.store import saving, transfer
from rlinf.store.export import TableFileError
from rlinf.store.files import BATCH_ROWS
from rlinf.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def store(db: Path):
    with RunStore(db) as s:
        saving.train_and_save(TrainConfig(algo="q", episodes=80, seeds=2, max_steps=200), s, "hard")
        yield s


def copy_of(store: RunStore, run_id: str) -> bytes:
    """The stored run "hard" as an episodes CSV under another run id (160 rows)."""
    return transfer.episodes_csv(store, ["hard"]).replace("hard,", f"{run_id},").encode()


@pytest.mark.parametrize(
    "cap, episodes",
    [
        pytest.param(None, 1_000_000, marks=pytest.mark.slow, id="the default cap, 3 M rows"),
        pytest.param(2 * BATCH_ROWS, BATCH_ROWS, id="a cap of two batches, three batches of rows"),
    ],
)
def test_a_small_parquet_file_of_more_rows_than_the_cap_is_refused_before_writing(
    store: RunStore, tmp_path: Path, cap: int | None, episodes: int
) -> None:
    """The row cap, not the file's size, refuses it, and nothing is kept of the batches written
    before the one that crossed it; at the default cap the file holds millions of rows (refused
    from its footer before a row is read: 15 ms where it took 22 s and 313 MB)."""
    path = tmp_path / "big.parquet"
    row_heavy_parquet(path, seeds=3, episodes=episodes, run_id="big")
    assert path.stat().st_size < 2_000_000
    size = store.path.stat().st_size
    limit = {} if cap is None else {"max_rows": cap}
    with pytest.raises(TableFileError, match=f"more than {cap or transfer.MAX_IMPORT_ROWS:,} rows") as err:
        transfer.import_csv(store, path, **limit)
    assert "\n" not in str(err.value)
    assert [r.run_id for r in store.list_runs()] == ["hard"] and store.path.stat().st_size == size


def test_the_rows_all_imports_keep_together_are_capped(store: RunStore, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(transfer, "MAX_IMPORTED_ROWS", 200)
    assert transfer.import_csv(store, copy_of(store, "one")) == ["one"]  # 160 of 200
    with pytest.raises(TableFileError, match="more than 40 rows.*RLINF_MAX_IMPORTED_ROWS"):
        transfer.import_csv(store, copy_of(store, "two"))
    assert [r.run_id for r in store.list_runs()] == ["hard", "one"]


def test_an_import_of_more_runs_than_asked_is_refused(store: RunStore) -> None:
    data = copy_of(store, "one") + copy_of(store, "two").split(b"\n", 1)[1]
    with pytest.raises(TableFileError, match="more than 1 runs"):
        transfer.import_csv(store, data, max_runs=1)
    assert [r.run_id for r in store.list_runs()] == ["hard"]


def test_a_session_s_imports_together_are_capped_and_the_page_says_so(
    store: RunStore, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(transfer, "MAX_IMPORT_ROWS", 250)
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.switch_page("pages/library.py")
    at.run()
    assert any("at most 250 rows" in c.value for c in at.caption)
    at.file_uploader[0].set_value(("one.csv", copy_of(store, "one"), "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert not at.error, [e.value for e in at.error]
    at.file_uploader[0].set_value(("two.csv", copy_of(store, "two"), "text/csv")).run()
    at.button(key="lib-import").click().run()
    errors = [e.value for e in at.error]
    assert len(errors) == 1 and "more than 90 rows" in errors[0], errors  # 250 - 160 left for this session
    assert [r.run_id for r in store.list_runs()] == ["hard", "one"]


def test_a_parquet_file_over_the_cap_is_refused_from_its_footer_before_a_row_is_read(
    store: RunStore, tmp_path: Path
) -> None:
    """Its data pages are wiped (only the footer is intact): the refusal is the row cap's, so no
    page was read; a 30 M-row file is refused as fast, in the footer's few kilobytes of memory."""
    path = tmp_path / "big.parquet"
    row_heavy_parquet(path, seeds=3, episodes=BATCH_ROWS, run_id="big")
    data = bytearray(path.read_bytes())
    footer = int.from_bytes(data[-8:-4], "little") + 8
    data[4 : len(data) - footer] = bytes(len(data) - footer - 4)  # every data page zeroed
    path.write_bytes(bytes(data))
    with pytest.raises(TableFileError, match=f"more than {2 * BATCH_ROWS:,} rows"):
        transfer.import_csv(store, path, max_rows=2 * BATCH_ROWS)
    with pytest.raises(TableFileError, match="not a readable Parquet file"):  # under the cap, the pages are read
        transfer.import_csv(store, path, max_rows=3 * BATCH_ROWS)
    assert [r.run_id for r in store.list_runs()] == ["hard"]
