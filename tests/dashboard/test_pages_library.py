"""The run library page, headless (AppTest) against a real SQLite store in a temporary file."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.config import TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.live import RunManager
from rlinf.store import saving, transfer
from rlinf.store.runstore import RunStore
from ui import state

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def store(db: Path):
    """A store holding two finished runs: Q-learning (labelled) and soft Q."""
    with RunStore(db) as s:
        saving.train_and_save(TrainConfig(algo="q", episodes=80, seeds=2), s, "hard", label="plain Q")
        saving.train_and_save(TrainConfig(algo="soft", beta=3.0, episodes=60, seeds=2), s, "soft")
        yield s


def page() -> AppTest:
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.switch_page("pages/library.py")
    at.run()
    assert not at.exception, at.exception
    return at


def shown(element) -> str:
    """What a st.success / st.warning / st.error shows: its markdown with the escapes undone."""
    return re.sub(r"\\(.)", r"\1", element.value)


def table_ids(at: AppTest) -> list[str]:
    return at.dataframe[0].value["Run id"].tolist()


def select(at: AppTest, *run_ids: str) -> None:
    at.multiselect(key="lib-select").set_value(list(run_ids))
    at.run()
    assert not at.exception, at.exception


def test_lists_filters_selects_and_overlays(store: RunStore) -> None:
    at = page()
    assert table_ids(at) == ["soft", "hard"]  # newest first
    frame = at.dataframe[0].value
    assert frame.set_index("Run id").loc["soft", ["Algorithm", "β", "Seeds", "Episodes", "of", "Status"]].tolist() == [
        "Soft Q-learning",
        "3",
        2,
        60,
        60,
        "done",
    ]
    at.text_input(key="lib-filter").set_value("plain").run()
    assert table_ids(at) == ["hard"]
    at.text_input(key="lib-filter").set_value("").run()
    at.selectbox(key="lib-sort").set_value("label").run()
    at.toggle(key="lib-desc").set_value(False).run()
    assert table_ids(at) == ["soft", "hard"]  # "Soft Q-learning β=3" sorts before "plain Q"

    assert not at.get("plotly_chart")
    select(at, "hard", "soft")
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    names = {t.get("name") for t in spec["data"]}
    assert {"plain Q · hard", "Soft Q-learning β=3 · soft"} <= names  # labels as the table shows them
    assert [b.label for b in at.get("download_button")] == [
        "Download episodes CSV (2 run(s))",
        "Download Q-table CSV",
        "Download episodes Parquet",
    ]


def test_the_parquet_download_holds_the_csv_rows(store: RunStore) -> None:
    import io

    import pandas as pd
    import pyarrow.parquet as pq

    at = page()
    select(at, "hard", "soft")
    button = at.get("download_button")[2]
    assert button.label == "Download episodes Parquet" and not button.proto.disabled
    # AppTest runs without a server runtime, so a deferred download's data is not reachable
    # through it: build both files as the buttons' callables do.
    csv = pd.read_csv(io.BytesIO(transfer.episodes_csv_file(store, ["hard", "soft"]).read()))
    table = pq.read_table(io.BytesIO(transfer.episodes_parquet(store, ["hard", "soft"])))
    assert table.column_names == list(csv.columns) and len(csv) == 80 * 2 + 60 * 2
    frame = table.to_pandas()
    assert frame["beta"].isna().tolist() == [True] * 160 + [False] * 120  # the q run's beta is empty
    pd.testing.assert_frame_equal(frame, csv, check_dtype=False, check_exact=True)


def test_rename(store: RunStore) -> None:
    at = page()
    select(at, "soft")
    at.text_input(key="lib-label-soft").set_value("soft β=3")
    at.button(key="lib-rename").click().run()
    assert store.get_run("soft").label == "soft β=3"
    assert shown(at.success[0]) == "Renamed soft to 'soft β=3'."
    assert at.dataframe[0].value.set_index("Run id").loc["soft", "Label"] == "soft β=3"


MARKDOWN_ATTACKS = ["![i](http://127.0.0.1:9/x.png)", "`x` **bold** :red[red] $x^2$", "<img src=x>", "[link](http://e)"]


@pytest.mark.parametrize("label", MARKDOWN_ATTACKS)
def test_a_label_is_shown_as_typed_never_as_markdown(store: RunStore, label: str) -> None:
    at = page()
    select(at, "soft")
    at.text_input(key="lib-label-soft").set_value(label)
    at.button(key="lib-rename").click().run()
    body = at.success[0].value
    assert shown(at.success[0]) == f"Renamed soft to {label!r}."
    unescaped = re.sub(r"\\.", "", body)  # what is left once every escaped character is removed
    for active in ("![", "](", "`", "**", ":red[", "$", "<"):
        assert active not in unescaped, body


def test_delete_asks_first(store: RunStore) -> None:
    at = page()
    select(at, "hard")
    at.button(key="lib-delete-ask").click().run()
    assert "Delete 1 run(s) with all their episodes? This cannot be undone: hard" in shown(at.warning[0])
    assert [r.run_id for r in store.list_runs()] == ["hard", "soft"]
    at.button(key="lib-delete-no").click().run()
    assert not at.warning and len(store.list_runs()) == 2

    at.button(key="lib-delete-ask").click().run()
    at.button(key="lib-delete-yes").click().run()
    assert [r.run_id for r in store.list_runs()] == ["soft"]
    assert shown(at.success[0]) == "Deleted 1 run(s)."
    assert table_ids(at) == ["soft"]
    assert at.multiselect(key="lib-select").value == []


def test_import_and_a_bad_import(store: RunStore, db: Path) -> None:
    good = re.sub("^soft,", "copy,", transfer.episodes_csv(store, ["soft"]), flags=re.M).encode()
    at = page()
    at.file_uploader[0].set_value(("copy.csv", good, "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert not at.error, at.error
    assert shown(at.success[0]) == "Imported 1 run(s) from copy.csv: copy"
    assert store.get_run("copy").status == "imported"
    assert "copy" in table_ids(at)
    assert at.file_uploader[0].value is None  # a fresh uploader: the file is not imported twice

    before = [(r.run_id, r.label, r.status) for r in store.list_runs()]
    bad = good.replace(b"run_id,env,algo", b"run_id,algo,env", 1)
    at.file_uploader[0].set_value(("bad.csv", bad, "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert shown(at.error[0]).startswith("Nothing was imported from bad.csv: wrong header")
    at.file_uploader[0].set_value(("again.csv", good, "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert "already in the run store" in shown(at.error[0])
    assert [(r.run_id, r.label, r.status) for r in store.list_runs()] == before


def test_the_restarted_app_shows_earlier_runs(db: Path, tmp_path: Path) -> None:
    """Runs made by an earlier app and by the CLI are listed by a fresh app; a run whose
    process died is shown as interrupted."""
    first = page()
    assert first.info[0].value.startswith("No stored runs yet")
    csv = tmp_path / "runs.csv"
    with RunStore(db) as s:
        saving.train_and_save(TrainConfig(episodes=40), s, "tmp")
        csv.write_text(transfer.episodes_csv(s, ["tmp"]))
        s.delete(["tmp"])
        s.create_run("orphan", TrainConfig().to_dict(), owner=f"{socket.gethostname()}:0:gone")
    first.file_uploader[0].set_value(("runs.csv", csv.read_bytes(), "text/csv")).run()
    first.button(key="lib-import").click().run()
    cli = subprocess.run(
        [sys.executable, "-m", "rlinf", "train", "--episodes", "50", "--save", "--run-id", "cli"],
        env={**os.environ, "RLINF_DB": str(db)},
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert cli.returncode == 0, cli.stderr

    state._store.clear()  # the server restarts: its process-wide resources are made afresh
    at = page()
    frame = at.dataframe[0].value.set_index("Run id")
    assert frame["Status"].to_dict() == {"cli": "done", "tmp": "imported", "orphan": "interrupted"}


def test_continue_an_interrupted_run(db: Path, tmp_path: Path) -> None:
    """Continue trains the run on from its saved chunk and opens the Train page streaming it."""
    with RunStore(db) as s:
        saving.train_and_save(TrainConfig(episodes=300, seeds=2), s, "cut", on_progress=lambda done, _: done < 100)
        assert s.get_run("cut").status == "stopped"
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.switch_page("pages/library.py")
    at.run()
    select(at, "cut")
    at.button(key="lib-continue").click().run()
    assert at.query_params["run"] == "cut"  # single values come back as str
    assert at.title[0].value == "Standard vs soft Q-learning, trained live"
    live = state.manager().get("cut")
    live.join(60)
    with RunStore(db) as s:
        assert (s.get_run("cut").status, s.get_run("cut").episodes_done) == ("done", 300)


def test_a_store_that_cannot_open_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("RLINF_DB", str(tmp_path / "file" / "runs.sqlite"))
    at = page()
    assert shown(at.error[0]).startswith(
        "The run store could not be opened, so no runs can be listed: cannot create the run store directory"
    )


def test_the_filter_matches_what_the_table_shows(store: RunStore) -> None:
    at = page()
    for text, ids in (
        ("Soft Q-learning", ["soft"]),
        ("soft q-learning β=3", ["soft"]),
        ("Q-learning", ["soft", "hard"]),
        ("expected", []),
        ("plain q", ["hard"]),
    ):
        at.text_input(key="lib-filter").set_value(text).run()
        assert table_ids(at) == ids, text
        assert all(text.lower() in " ".join(map(str, row)).lower() for row in at.dataframe[0].value.itertuples())


def test_a_tweaked_run_is_labelled_by_its_tweaks_and_its_world_edit(db: Path) -> None:
    with RunStore(db) as s:
        manager = RunManager(store=s)
        live = manager.start(TrainConfig(algo="soft", beta=1.0, episodes=200, seeds=1), run_id="tweaked", throttle=400)
        live.set_params(beta=10.0)
        live.edit_cell(CellEdit(24, "reward", -5.0))
        live.join(60)
        assert [e.param for e in s.events("tweaked")] == ["beta", "edit"]
        saving.train_and_save(TrainConfig(algo="q", episodes=30), s, "plain")
        at = page()
        table = at.dataframe[0].value.set_index("Run id")
        assert table.loc["tweaked", ["Label", "Changes"]].tolist() == [
            "Soft Q-learning β 1→10 · world edited ×1",
            "β tweaked · world edited ×1",
        ]
        assert table.loc["plain", ["Label", "Changes"]].tolist() == ["Q-learning", ""]
        assert table.loc[["tweaked", "plain"], "β"].tolist() == ["1→10", "—"]  # β as it changed, not the start
        at.text_input(key="lib-filter").set_value("tweaked").run()
        assert table_ids(at) == ["tweaked"]
        at.text_input(key="lib-filter").set_value("1→10").run()
        assert table_ids(at) == ["tweaked"]
        manager.stop_all()


def test_an_import_with_a_missing_episode_says_which_run_and_what_is_expected(store: RunStore) -> None:
    text = re.sub("^soft,", "copy,", transfer.episodes_csv(store, ["soft"]), flags=re.M)
    gap = "\n".join(r for r in text.splitlines() if not r.startswith("copy,CliffWalking-v1,soft,0,49,")) + "\n"
    at = page()
    at.file_uploader[0].set_value(("gap.csv", gap.encode(), "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert [shown(e) for e in at.error] == [
        "Nothing was imported from gap.csv: run copy, seed 0: 1 of its episodes 0..59 are missing (it has 59 rows); "
        "every seed needs each episode 0..n-1"
    ]


def test_filter_sort_and_selection_survive_a_page_change(store: RunStore) -> None:
    at = page()
    at.text_input(key="lib-filter").set_value("soft").run()
    at.selectbox(key="lib-sort").set_value("label").run()
    select(at, "soft")
    at.switch_page("pages/theory.py").run()
    at.switch_page("pages/library.py").run()
    assert not at.exception
    assert at.text_input(key="lib-filter").value == "soft" and at.selectbox(key="lib-sort").value == "label"
    assert at.multiselect(key="lib-select").value == ["soft"] and table_ids(at) == ["soft"]


def test_a_run_too_short_for_the_overlays_bins_is_named_not_dropped(db: Path) -> None:
    with RunStore(db) as s:
        saving.train_and_save(TrainConfig(algo="q", episodes=4200, seeds=1), s, "long")
        saving.train_and_save(TrainConfig(algo="q", episodes=2, seeds=1, seed=7), s, "short")
    at = page()
    select(at, "long", "short")
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    assert not any("short" in (t.get("name") or "") for t in spec["data"])  # one bin is 3 episodes
    assert [shown(i) for i in at.info] == ["Not drawn: Q-learning · short (2 episodes, fewer than one bin of 3)."]


def test_renaming_a_run_that_trains_here_renames_it_on_the_train_page_too(db: Path) -> None:
    at = page()  # the page's own process-wide manager and store
    live = state.manager().start(TrainConfig(algo="q", episodes=100_000, seeds=1), run_id="busy", throttle=20)
    try:
        at.run()
        select(at, "busy")
        at.text_input(key="lib-label-busy").set_value("not yours").run()
        at.button(key="lib-rename").click().run()  # this session did not start it: no renaming it
        assert [shown(e) for e in at.error] == [
            "busy belongs to the session that started it on this server: only it can rename the run"
        ]
        assert live.snapshot().label == "Q-learning" and state.manager().get("busy").status == "running"
        at.session_state["run_keys"] = {"busy": live.token}  # as if this session had started it
        at.run()
        select(at, "busy")
        at.text_input(key="lib-label-busy").set_value("my name").run()
        at.button(key="lib-rename").click().run()
        assert live.snapshot().label == "my name"  # what the Train page's run table reads
        at.text_input(key="lib-label-busy").set_value("").run()
        at.button(key="lib-rename").click().run()
        assert live.snapshot().label == "Q-learning"
    finally:
        live.stop()
        live.join(10)
