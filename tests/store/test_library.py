"""The run library against real SQLite files: saved CLI runs, kills, continuing, export/import."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rlinf.cli import main
from rlinf.core.config import TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.events import Event
from rlinf.core.mdp import EnvError
from rlinf.core.training import TrainingRun, build_mdp, train
from rlinf.live import RunManager
from rlinf.store import catalog, resume, saving, transfer
from rlinf.store.export import EPISODE_COLUMNS, TableFileError, to_csv_text
from rlinf.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[2]
CHUNK = 50  # episodes per stored chunk of `train --save` (training.train's default)
# Soft Q at β = 1 wanders until the step cap: slow enough per chunk to be killed mid-run.
LONG = TrainConfig(algo="soft", beta=1.0, episodes=2000, seeds=2, max_steps=500)
LONG_ARGS = ["--algo", "soft", "--beta", "1", "--episodes", "2000", "--seeds", "2", "--max-steps", "500"]


@pytest.fixture
def store(db: Path):
    with RunStore(db) as s:
        yield s


@pytest.fixture(scope="module")
def long_reference() -> str:
    """The LONG run trained uninterrupted, as episodes-CSV text without its run_id column."""
    return _without_run_id(train(LONG, run_id="ref").episode_table())


def _without_run_id(table: dict) -> str:
    return to_csv_text(EPISODE_COLUMNS[1:], table)


def _cli(db: Path, *args: str) -> subprocess.Popen:
    env = {**os.environ, "RLINF_DB": str(db), "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "rlinf", *args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _assert_whole_chunks(columns: dict, run_id: str, n_seeds: int) -> int:
    """Each seed holds episodes 0..n-1 with n a whole number of chunks; return n."""
    mine = columns["run_id"] == run_id
    seeds, episodes = columns["seed"][mine], columns["episode"][mine]
    n = episodes.size // n_seeds
    assert n % CHUNK == 0, f"{episodes.size} rows is not whole chunks of {CHUNK} x {n_seeds} seeds"
    for seed in range(n_seeds):
        assert np.array_equal(episodes[seeds == seed], np.arange(n)), f"seed {seed} has a gap"
    return n


def _snapshot(path: Path) -> tuple:
    """Everything in the store file, to check that a failed action changed nothing."""
    with contextlib.closing(sqlite3.connect(path)) as conn:
        return tuple(
            tuple(conn.execute(f"SELECT * FROM {table} ORDER BY 1, 2").fetchall())
            for table in ("runs", "episodes", "events")
        )


# ------------------------------------------------- the CLI writes, a reader reads, a kill
def test_cli_saves_while_a_reader_reads(db: Path, tmp_path: Path, long_reference: str) -> None:
    """The CLI writing chunks while another process's store lists and reads them: no lock
    errors, never half a chunk, no row lost; the stored run exports the CLI's own CSV."""
    store = RunStore(db)
    proc = _cli(db, "train", *LONG_ARGS, "--run-id", "saved", "--save", "--out", str(tmp_path / "cli.csv"))
    errors: list[BaseException] = []
    seen: list[int] = []

    def read() -> None:
        try:
            running = True
            while running:  # the last read after the CLI's end: at least one, however loaded the machine
                running = proc.poll() is None
                runs = store.list_runs()
                if runs:
                    columns = store.episodes([r.run_id for r in runs])
                    seen.append(_assert_whole_chunks(columns, "saved", LONG.seeds))
                time.sleep(0.02)
        except BaseException as exc:
            errors.append(exc)

    reader = threading.Thread(target=read)
    reader.start()
    out, err = proc.communicate(timeout=120)
    reader.join(30)
    assert proc.returncode == 0, err
    assert not errors, errors
    assert seen and seen == sorted(seen)  # never a chunk taken back
    record = store.get_run("saved")
    assert (record.status, record.episodes_done) == ("done", LONG.episodes)
    assert _assert_whole_chunks(store.episodes(["saved"]), "saved", LONG.seeds) == LONG.episodes
    assert transfer.episodes_csv(store, ["saved"]) == (tmp_path / "cli.csv").read_text()
    assert _without_run_id(store.episodes(["saved"])) == long_reference
    store.close()


@pytest.mark.slow
def test_killed_cli_run_keeps_its_chunks_and_continues_bit_for_bit(db: Path) -> None:
    """Killed mid-run whatever the machine's load: the run is far longer than the test (about
    10^9 agent-steps), so it is still training when it is killed after its second chunk, and its
    continuation is compared with the same config trained uninterrupted to the same episode."""
    endless = ["--algo", "soft", "--beta", "1", "--episodes", "1000000", "--seeds", "2", "--max-steps", "500"]
    config = TrainConfig(algo="soft", beta=1.0, episodes=1_000_000, seeds=2, max_steps=500)
    proc = _cli(db, "train", *endless, "--run-id", "victim", "--save")
    watcher = RunStore(db)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        with contextlib.suppress(KeyError):
            if watcher.get_run("victim").episodes_done >= 2 * CHUNK:
                break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    watcher.close()

    store = RunStore(db)  # reopened, as a restarted app would
    record = store.get_run("victim")
    assert record.status == "running"
    n = _assert_whole_chunks(store.episodes(["victim"]), "victim", config.seeds)
    assert 2 * CHUNK <= n == record.episodes_done < config.episodes
    assert store.load_state("victim").episodes_done == n
    assert store.mark_interrupted() == ["victim"]
    assert store.get_run("victim").status == "interrupted"

    live = RunManager(store=store).continue_run("victim")
    while live.snapshot().episodes_done < n + 2 * CHUNK:
        assert live.alive, live.snapshot().error
        time.sleep(0.01)
    live.stop()
    live.join(120)
    assert live.snapshot().status == "stopped", live.snapshot().error
    m = store.get_run("victim").episodes_done
    assert m >= n + 2 * CHUNK
    reference = TrainingRun.start(config, "ref")
    while reference.episodes_done < m:  # chunked training is bit for bit one long call
        reference.step(min(CHUNK, m - reference.episodes_done))
    assert _without_run_id(store.episodes(["victim"])) == _without_run_id(reference.episode_table())
    store.close()


def test_continue_restores_tweaks_and_world_edits(store: RunStore) -> None:
    """A run stopped after a β change and a world edit continues with both in force, and its
    rows equal a run given the same changes at the same episodes without a stop."""
    config = TrainConfig(algo="soft", beta=2.0, episodes=400, seeds=2, max_steps=200)
    edit = CellEdit(state=30, kind="cliff")
    manager = RunManager(store=store)
    live = manager.start(config, run_id="tweaked", throttle=200)  # 20 episodes a chunk, 10 chunks/s
    while live.snapshot().episodes_done < 40:
        time.sleep(0.01)
    live.set_params(beta=5.0)
    live.edit_cell(edit)
    while len(live.snapshot().events) < 2:  # each lands at a chunk's end: the edit can come a chunk later
        time.sleep(0.01)
    changed_at = live.snapshot().events[-1].episode
    while live.snapshot().episodes_done < changed_at + 40:
        time.sleep(0.01)
    live.stop()
    live.join(30)
    assert store.get_run("tweaked").status == "stopped"
    stopped_at = store.get_run("tweaked").episodes_done

    restored = resume.restore_run(store, "tweaked")
    assert (restored.hyper.beta, restored.world_rev, restored.config.edits) == (5.0, 1, (edit,))
    assert restored.episodes_done == restored.history.n == stopped_at

    live = manager.continue_run("tweaked", session=[live.token])  # its session continues it
    live.join(60)
    assert store.get_run("tweaked").status == "done"

    reference = TrainingRun.start(config, "tweaked")  # the same changes at the same episodes, no stop
    for event in store.events("tweaked"):
        reference.step(event.episode - reference.episodes_done)
        if event.param == "beta":  # as LiveRun applies it: the soft Q-table rescaled by β_new/β_old
            reference.state.q *= event.value / reference.hyper.beta
            reference.hyper = replace(reference.hyper, beta=event.value)
        else:
            reference.config = reference.config.with_(edits=(edit,))
            reference.mdp = build_mdp(reference.config)
            reference.world_rev += 1
    reference.step(config.episodes - reference.episodes_done)
    assert transfer.episodes_csv(store, ["tweaked"]) == to_csv_text(EPISODE_COLUMNS, reference.episode_table())
    assert [e.param for e in store.events("tweaked")] == ["beta", "edit"]


def test_only_interrupted_or_stopped_runs_continue(store: RunStore, tmp_path: Path) -> None:
    saving.train_and_save(TrainConfig(episodes=60), store, "done")
    path = tmp_path / "done.csv"
    path.write_text(transfer.episodes_csv(store, ["done"]).replace("done,", "copy,"))
    transfer.import_csv(store, path)
    for run_id, why in (("done", "is done"), ("copy", "is imported"), ("nope", "no run 'nope'")):
        with pytest.raises(catalog.LibraryError, match=why):
            RunManager(store=store).continue_run(run_id)


# ------------------------------------------------------------- export and import
def _two_runs(store: RunStore) -> list[str]:
    saving.train_and_save(TrainConfig(algo="q", episodes=120, seeds=2), store, "hard", label="Q")
    saving.train_and_save(TrainConfig(algo="soft", beta=3.0, episodes=100, seeds=3, seed=4), store, "soft")
    return ["soft", "hard"]


def test_export_import_export_is_byte_identical(store: RunStore, tmp_path: Path) -> None:
    run_ids = _two_runs(store)
    first = tmp_path / "first.csv"
    transfer.export_runs(store, run_ids, first, tmp_path / "q.csv")
    assert (tmp_path / "q.csv").read_text().startswith("run_id,seed,state,row,col,action,q,pi\nsoft,4,0,")

    with RunStore(tmp_path / "other.sqlite") as other:
        assert transfer.import_csv(other, first) == ["soft", "hard"]
        second = tmp_path / "second.csv"
        transfer.export_runs(other, run_ids, second)
        assert second.read_bytes() == first.read_bytes()
        soft = other.get_run("soft")
        assert soft.status == "imported" and soft.episodes_done == 100
        assert soft.config == {
            "env": "CliffWalking-v1",
            "algo": "soft",
            "seeds": 3,
            "seed": 4,
            "episodes": 100,
            "alpha": 0.8,
            "gamma": 0.95,
            "beta": 3.0,
            "eps_start": 0.9,
            "eps_end": 0.9 - 99 * 0.001,
        }
        assert "beta" not in other.get_run("hard").config
        hist = catalog.load_histories(other, ["hard"])["hard"]
        assert (hist.n_seeds, hist.n) == (2, 120)
        assert np.array_equal(hist.returns, catalog.load_histories(store, ["hard"])["hard"].returns)


def test_seeds_above_2_53_survive_export_show_and_import(store: RunStore, tmp_path: Path) -> None:
    """A run at seeds 2**62 - 1 and 2**62 exports those seeds (not one float-rounded seed twice),
    `runs show` averages its own 3 episodes, and the export re-imports and re-exports unchanged."""
    top = 2**62
    config = TrainConfig(algo="q", episodes=3, seeds=2, seed=top - 1, max_steps=50)
    saving.train_and_save(config, store, "big")
    direct = to_csv_text(EPISODE_COLUMNS, train(config, run_id="big").episode_table())
    first = tmp_path / "first.csv"
    transfer.export_runs(store, ["big"], first)
    assert first.read_text() == direct
    assert [line.split(",")[3] for line in direct.splitlines()[1:]] == [str(top - 1)] * 3 + [str(top)] * 3
    assert "mean return of the last 3 episodes" in catalog.show_text(store, "big")
    assert catalog.overlay_history(store, "big", stride=3).n_seeds == 2
    with RunStore(tmp_path / "other.sqlite") as other:
        assert transfer.import_csv(other, first) == ["big"]
        second = tmp_path / "second.csv"
        transfer.export_runs(other, ["big"], second)
        assert second.read_bytes() == first.read_bytes()


def _tweaked_run(store: RunStore) -> str:
    """A live soft-Q run: β 1→10 near episode 50, then ε 0.05 and α 0.5 near episode 150."""
    manager = RunManager(store=store)
    try:
        live = manager.start(TrainConfig(algo="soft", beta=1.0, episodes=300, seeds=2, max_steps=100), throttle=300)
        for at, change in ((50, {"beta": 10.0}), (150, {"epsilon": 0.05, "alpha": 0.5})):
            while live.snapshot().episodes_done < at:
                time.sleep(0.01)
            live.set_params(**change)
        live.join(60)
        assert store.get_run(live.run_id).status == "done"
        return live.run_id
    finally:
        manager.stop_all()


def test_an_imported_run_keeps_its_tweaks(store: RunStore, tmp_path: Path) -> None:
    """The rows of a tweaked run carry its changes; an import rebuilds them as events (it said
    nothing changed, and took the last row's ε as the schedule's end), so its label and Changes
    are the original's, and export -> import -> export is byte-identical."""
    run_id = _tweaked_run(store)
    original = catalog.current_row(store, store.get_run(run_id))
    assert "β 1→10" in original["label"] and "ε→0.05" in original["label"] and "α 0.8→0.5" in original["label"]
    first = tmp_path / "first.csv"
    transfer.export_runs(store, [run_id], first)
    with RunStore(tmp_path / "other.sqlite") as other:
        assert transfer.import_csv(other, first) == [run_id]
        imported = catalog.current_row(other, other.get_run(run_id))
        assert (imported["label"], imported["changes"]) == (original["label"], original["changes"])
        assert imported["changes"] == "β, ε, α tweaked"

        def changes(events: list[Event]) -> list[tuple]:
            return sorted((e.episode, e.param, float(e.value)) for e in events)

        assert changes(other.events(run_id)) == changes(store.events(run_id))
        config = other.get_run(run_id).config
        start = store.get_run(run_id).config
        assert {k: config[k] for k in ("alpha", "beta", "eps_start")} == {
            k: start[k] for k in ("alpha", "beta", "eps_start")
        }
        second = tmp_path / "second.csv"
        transfer.export_runs(other, [run_id], second)
        assert second.read_bytes() == first.read_bytes()
        with RunStore(tmp_path / "third.sqlite") as third:  # and the rebuilt events rebuild again
            transfer.import_csv(third, second)
            assert changes(third.events(run_id)) == changes(other.events(run_id))


def test_show_and_the_library_columns_give_a_tweaked_run_as_it_is_now(store: RunStore) -> None:
    """`runs show` printed the label stored at the start, and the β / ε columns the starting
    values; now all three say what the run has had (β 1→10; the schedule, then ε 0.05)."""
    run_id = _tweaked_run(store)
    catalog.rename_run(store, run_id, "mine")  # a custom label keeps its tweaks too
    row = catalog.current_row(store, store.get_run(run_id))
    assert row["label"] == "mine · β 1→10 · ε→0.05 · α 0.8→0.5"
    assert row["beta"] == 1.0 and row["beta_shown"] == "1→10"
    assert row["epsilon"] == "0.9→0.1 (−0.001/ep), then 0.05"
    assert catalog.show_text(store, run_id).splitlines()[0] == f"run      {run_id}  ({row['label']})"
    header, line = catalog.list_text(store).splitlines()
    assert line.split("  ")[0] == run_id and f"  {row['label']}  " in line
    assert line[header.index("beta") :].split()[0] == "1→10"


def test_an_imported_hand_written_schedule_and_tweaks(store: RunStore, tmp_path: Path) -> None:
    """A CSV written by hand: ε decays 0.5 by 0.1 an episode to a floor of 0.2, then is set to 0.3
    at episode 6; α changes at episode 2. The import reads exactly that off the rows."""
    header = ",".join(EPISODE_COLUMNS)
    eps = [0.5, 0.4, 0.3, 0.2, 0.2, 0.2, 0.3, 0.3]
    lines = [header] + [
        f"hand,CliffWalking-v1,q,{seed},{ep},-13,13,0,{e:g},,{0.8 if ep < 2 else 0.4:g},0.95,0,0"
        for seed in (7, 8)
        for ep, e in enumerate(eps)
    ]
    path = tmp_path / "hand.csv"
    path.write_text("\n".join(lines) + "\n")
    assert transfer.import_csv(store, path) == ["hand"]
    config = store.get_run("hand").config
    assert (config["eps_start"], config["eps_end"], config["eps_decay"], config["alpha"]) == (0.5, 0.2, 0.1, 0.8)
    assert store.events("hand") == [
        Event(2, "alpha", 0.4),
        Event(6, "epsilon", 0.3),
    ]
    assert catalog.current_row(store, store.get_run("hand"))["label"] == "Q-learning · ε→0.3 · α 0.8→0.4"


def _good_csv(store: RunStore) -> str:
    saving.train_and_save(TrainConfig(episodes=20, seeds=2), store, "orig")
    return transfer.episodes_csv(store, ["orig"]).replace("orig,", "new,")


def _rows(text: str) -> list[str]:
    return text.splitlines()


BAD_IMPORTS = {
    "wrong header": (lambda t: t.replace("run_id,env,algo", "run_id,algo,env", 1), "wrong header"),
    "wrong types": (
        lambda t: t.replace(",CliffWalking-v1,q,0,3,", ",CliffWalking-v1,q,0,three,", 1),
        "column episode, row 5: 'three' is not an integer",
    ),
    "missing column": (
        lambda t: "\n".join(",".join(r.split(",")[:-1]) for r in _rows(t)),
        r"missing column\(s\) world_rev",
    ),
    "duplicate rows": (lambda t: t + _rows(t)[3] + "\n", "duplicate row 42: run new, seed 0, episode 2"),
    "binary file": (
        lambda t: b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)),
        "not a CSV file: it contains binary",
    ),
    "not UTF-8": (lambda t: t.encode("utf-16"), "not a CSV file"),
    "empty file": (lambda t: "", "the CSV is empty"),
    "no rows": (lambda t: _rows(t)[0] + "\n", "a header but no rows"),
    "ragged row": (lambda t: t.replace(",0\n", ",0,7\n", 1), "row 2 has 15 fields"),
    "gap in episodes": (
        lambda t: "\n".join(r for r in _rows(t) if ",q,1,7," not in r) + "\n",
        r"run new, seed 1: 1 of its episodes 0\.\.19 are missing \(it has 19 rows\)",
    ),
    "seed cut short": (
        lambda t: "\n".join(r for r in _rows(t) if ",q,1,19," not in r) + "\n",
        "run new: seed 1 has 19 episodes but seed 0 has 20; every seed needs the same number",
    ),
    "seed starts late": (
        lambda t: "\n".join(r for r in _rows(t) if ",q,1,0," not in r) + "\n",
        "run new, seed 1: its episodes start at 1",
    ),
    "unknown algo": (lambda t: t.replace(",q,", ",dqn,"), "unknown algo 'dqn'"),
    "two envs in one run": (
        lambda t: t.replace("CliffWalking-v1,q,1,", "FrozenLake-v1,q,1,"),
        "column env has several values",
    ),
    "control characters": (lambda t: t.replace("new,", "new\x1b[31m,"), "is not a plain name"),
    "infinite return": (lambda t: t.replace(",0.9,,0.8,", ",0.9,inf,0.8,", 1), "not a number|not a finite"),
}


@pytest.mark.parametrize("case", list(BAD_IMPORTS))
def test_malformed_import_names_the_problem_and_changes_nothing(store: RunStore, db: Path, case: str) -> None:
    corrupt, message = BAD_IMPORTS[case]
    data = corrupt(_good_csv(store))
    before = _snapshot(db)
    with pytest.raises(TableFileError, match=message) as err:
        transfer.import_csv(store, data.encode() if isinstance(data, str) else data)
    assert "\n" not in str(err.value)
    assert _snapshot(db) == before


def test_huge_and_existing_imports_change_nothing(store: RunStore, db: Path, tmp_path: Path) -> None:
    text = _good_csv(store)
    before = _snapshot(db)
    path = tmp_path / "big.csv"
    path.write_text(text)
    with pytest.raises(TableFileError, match=r"KiB: imports are limited to 1\.0 KiB"):
        transfer.import_csv(store, path, max_bytes=1024)
    # Two runs, the second already stored: the first must not be half-imported either.
    both = text + "\n".join(r for r in _rows(transfer.episodes_csv(store, ["orig"]))[1:]) + "\n"
    with pytest.raises(catalog.LibraryError, match=r"run\(s\) 'orig' already in the run store.*nothing was imported"):
        transfer.import_csv(store, both.encode())
    assert _snapshot(db) == before
    assert transfer.import_csv(store, text.encode()) == ["new"]


def test_delete_and_rename(store: RunStore) -> None:
    run_ids = _two_runs(store)
    catalog.rename_run(store, "soft", "  soft β=3  ")
    assert store.get_run("soft").label == "soft β=3"
    with pytest.raises(catalog.LibraryError, match="one line"):
        catalog.rename_run(store, "soft", "a\nb")
    store.create_run("busy", TrainConfig().to_dict())
    with pytest.raises(catalog.LibraryError, match="'busy' are still training"):
        catalog.delete_runs(store, [*run_ids, "busy"])
    with pytest.raises(catalog.LibraryError, match="no run 'nope'"):
        catalog.delete_runs(store, ["hard", "nope"])
    assert [r.run_id for r in store.list_runs()] == ["hard", "soft", "busy"]
    assert catalog.delete_runs(store, run_ids) == 2
    assert [r.run_id for r in store.list_runs()] == ["busy"]


def test_filter_and_sort_rows(store: RunStore) -> None:
    _two_runs(store)
    rows = [catalog.run_row(r) for r in store.list_runs()]
    assert [r["run_id"] for r in catalog.filter_rows(rows, "SOFT")] == ["soft"]
    assert [r["run_id"] for r in catalog.filter_rows(rows, statuses=["done"], envs=["Taxi-v4"])] == []
    assert [r["run_id"] for r in catalog.sort_rows(rows, "beta")] == ["soft", "hard"]  # no β last
    assert [r["run_id"] for r in catalog.sort_rows(rows, "created", descending=True)] == ["soft", "hard"]
    assert rows[0]["epsilon"] == "0.9→0.1 (−0.001/ep)" and rows[1]["beta"] == 3.0


# ------------------------------------------------------------------- the runs CLI
def test_runs_cli_exit_codes(db: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    def run(*argv: str) -> tuple[int, str, str]:
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        out, err = capsys.readouterr()
        return code, out, err

    assert run("runs", "list") == (0, f"no runs in {db}\n", "")
    assert run("train", "--episodes", "60", "--seeds", "2", "--save", "--run-id", "a")[0] == 0
    code, out, _ = run("runs", "list")
    assert (
        code == 0
        and out.splitlines()[1].split()
        == [
            "a",
            "Q-learning",  # the label as the dashboard shows it (the CLI stored none)
            "CliffWalking-v1",
            "q",
            "2",
            "60/60",
            "done",
            *out.splitlines()[1].split()[-2:],
        ]
    )
    code, out, _ = run("runs", "show", "a")
    assert code == 0 and "status   done" in out and "mean return of the last 60 episodes" in out
    out_csv = tmp_path / "a.csv"
    assert run("runs", "export", "a", "--out", str(out_csv), "--q-out", str(tmp_path / "q.csv"))[0] == 0
    assert run("runs", "import", str(out_csv)) == (
        2,
        "",
        "rlinf runs: error: run(s) 'a' already in the run store: delete them first, or change "
        "their run_id in the file; nothing was imported\n",
    )
    assert run("train", "--episodes", "60", "--seeds", "2", "--save", "--run-id", "a")[0] == 2
    assert run("train", "--episodes", "60")[2] == "rlinf train: error: give --out FILE, --save, or both\n"
    for argv in (
        ("runs", "show", "nope"),
        ("runs", "export", "nope", "--out", str(tmp_path / "x.csv")),
        ("runs", "delete", "a", "nope"),
        ("runs", "import", str(tmp_path / "missing.csv")),
        ("runs", "export", "a", "--out", str(tmp_path / "no" / "dir.csv")),
        ("runs",),
        ("runs", "export", "a"),
    ):
        code, out, err = run(*argv)
        assert code == 2 and out == "" and err.count("\n") == 1, (argv, err)
    assert not (tmp_path / "x.csv").exists()
    assert run("runs", "delete", "a") == (0, "deleted 1 run(s)\n", "")
    assert run("runs", "import", str(out_csv)) == (0, "imported 1 run(s): a\n", "")


@pytest.mark.parametrize("env", ["Nope-v0", "CartPole-v1"])
def test_train_save_with_a_bad_env_stores_nothing(db: Path, capsys: pytest.CaptureFixture, env: str) -> None:
    """README: a bad env exits 2 with one line "and writes nothing": no `error` run is left behind
    (a retry with the same id said "already exists"), and the CLI does not even create the store."""
    argv = ["train", "--env", env, "--episodes", "3", "--save", "--run-id", "bad"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and env in err
    assert not db.exists()
    with RunStore(db) as store:
        with pytest.raises(EnvError):
            saving.train_and_save(TrainConfig(env=env, episodes=3), store, "bad")
        assert store.list_runs() == []
    assert main(["train", "--episodes", "3", "--save", "--run-id", "bad"]) == 0


def test_sweep_save_over_a_stored_id_is_refused_before_training(
    db: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """README's sequence: `train --algo soft --beta 10 --save`, then a sweep over β 10 with --save.
    The sweep saved the configs before the clash, then exited 2 without its CSV, and could never
    succeed again; now it refuses up front, naming the id, and stores and writes nothing."""
    small = ["--seeds", "2", "--episodes", "10", "--max-steps", "50"]
    assert main(["train", "--algo", "soft", "--beta", "10", *small, "--save"]) == 0
    capsys.readouterr()
    before = _snapshot(db)
    out = tmp_path / "sweep.csv"
    sweep = ["sweep", "--betas", "1,10", *small, "--save", "--out", str(out)]
    assert main(sweep) == 2
    _, err = capsys.readouterr()
    with RunStore(db) as store:
        (taken,) = [r.run_id for r in store.list_runs()]
    assert err.count("\n") == 1 and repr(taken) in err and "--seed" in err and "nothing was trained" in err
    assert _snapshot(db) == before and not out.exists()
    assert main(["sweep", "--betas", "1,1", *small, "--save", "--out", str(out)]) == 2
    assert "twice" in capsys.readouterr().err and _snapshot(db) == before and not out.exists()
    # what the message suggests works, and saves exactly the ids that were checked
    assert main([*sweep, "--seed", "1"]) == 0
    assert out.exists()
    with RunStore(db) as store:
        saved = {r.run_id for r in store.list_runs()} - {taken}
        configs = [TrainConfig(algo="q", seeds=2, seed=1, episodes=10, max_steps=50)]
        configs += [configs[0].with_(algo="soft", beta=b) for b in (1.0, 10.0)]
        assert saved == {c.default_run_id() for c in configs}


def test_runs_list_shows_a_tweaked_run_by_its_label_as_it_is_now(tmp_path: Path) -> None:
    """`runs list` and the library page name a run as the Train page does: its tweaks included."""
    from rlinf.live import RunManager

    store = RunStore(tmp_path / "runs.sqlite")
    manager = RunManager(store=store)
    try:
        live = manager.start(TrainConfig(algo="soft", beta=1.0, episodes=600, seeds=2), throttle=400.0)  # 1.5 s
        while live.snapshot().episodes_done < 100:
            time.sleep(0.02)
        live.set_params(beta=10.0)
        live.join(60)
        shown = live.snapshot().label
        assert "1→10" in shown
        line = next(x for x in catalog.list_text(store).splitlines() if x.startswith(live.run_id))
        assert shown in line
        (row,) = [catalog.current_row(store, r) for r in store.list_runs()]
        assert row["label"] == shown and row["changes"] == "β tweaked"
    finally:
        manager.stop_all()
        store.close()
