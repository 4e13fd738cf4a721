"""Attacks on the library and the run store, reproduced first, then shown refused or harmless.

Real SQLite files and real training; every reference value is computed here with numpy.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from rlinf.cli import main
from rlinf.cli.common import seed_blocks
from rlinf.core.config import TrainConfig
from rlinf.core.ids import MAX_RUN_ID, IdError, check_run_id, is_run_id
from rlinf.core.training import train
from rlinf.live import CapacityError, NotOwnerError, RunManager
from rlinf.store import catalog, saving, transfer
from rlinf.store.export import (
    EPISODE_COLUMNS,
    MAX_LINE_BYTES,
    TableFileError,
    csv_chunks,
    episode_batches,
    to_csv_text,
)
from rlinf.store.runstore import RunStore, StoreError

SMALL = TrainConfig(episodes=30, seeds=2)
ATTACK_IDS = [
    '=HYPERLINK("http://evil/x","y")',
    "+1+cmd",
    "@SUM(A1)",
    "-x",
    "a\nb",
    "a\x1b[31mred",
    "x" * (MAX_RUN_ID + 1),
    "![i](http://host/x.png)",
    "`code`",
    "<a href=x>y</a>",
    "a b",
    "",
]


@pytest.fixture
def store(db: Path):
    with RunStore(db) as s:
        yield s


def _exported(store: RunStore, run_id: str = "good") -> str:
    saving.train_and_save(SMALL, store, run_id)
    return transfer.episodes_csv(store, [run_id])


def _set(text: str, column: str, value: str, row: int = 1) -> str:
    """The CSV with one cell replaced (row 1 = the first data row)."""
    rows = list(csv.reader(io.StringIO(text)))
    rows[row][EPISODE_COLUMNS.index(column)] = value
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(rows)
    return out.getvalue()


# ------------------------------------------------------------------------------------ run ids
@pytest.mark.parametrize("bad", ATTACK_IDS)
def test_run_ids_outside_the_safe_set_are_refused_everywhere(store: RunStore, bad: str) -> None:
    assert not is_run_id(bad)
    with pytest.raises(IdError, match="is not a plain name") as err:
        check_run_id(bad)
    assert "\n" not in str(err.value) and "\x1b" not in str(err.value) and len(str(err.value)) < 300
    with pytest.raises(ValueError, match="is not a plain name"):
        store.create_run(bad, SMALL.to_dict())
    with pytest.raises(ValueError, match="is not a plain name"):
        RunManager().start(SMALL, run_id=bad)
    assert store.list_runs() == []


def test_every_id_rlinf_makes_itself_is_safe() -> None:
    for config in (
        TrainConfig(algo="soft", beta=1e4),
        TrainConfig(env="rlinf/GridWorld-v0"),
        TrainConfig(algo="expected_sarsa", seed=2**62),
        TrainConfig(algo="soft", beta=1e-3),
    ):
        assert is_run_id(config.default_run_id() + "-a1b2c3"), config.default_run_id()


def test_an_import_refuses_a_formula_run_id(store: RunStore, db: Path) -> None:
    text = _exported(store).replace("good,", '"=HYPERLINK(""http://evil/"",""x"")",')
    with pytest.raises(TableFileError, match="column run_id: run id .* is not a plain name"):
        transfer.import_csv(store, text.encode())
    assert [r.run_id for r in store.list_runs()] == ["good"]


# --------------------------------------------------------------------------- formula export
def test_export_neutralises_formula_cells_and_keeps_numbers() -> None:
    table = {c: np.zeros(4) for c in EPISODE_COLUMNS}
    table["run_id"] = np.array(["=HYPERLINK(1)", "+SUM(A1)", "@x", "-cmd"], dtype=object)
    table["env"] = np.array(["-13.0", "\tTab", "CliffWalking-v1", "a=b"], dtype=object)
    table["algo"] = np.array(["q"] * 4, dtype=object)
    table["return"] = np.array([-13.0, -1e-05, 2.5, -100.0])
    rows = list(csv.reader(io.StringIO(to_csv_text(EPISODE_COLUMNS, table))))[1:]
    assert [r[0] for r in rows] == ["'=HYPERLINK(1)", "'+SUM(A1)", "'@x", "'-cmd"]
    assert [r[1] for r in rows] == ["-13.0", "'\tTab", "CliffWalking-v1", "a=b"]
    assert [r[5] for r in rows] == ["-13.0", "-1e-05", "2.5", "-100.0"]  # numbers untouched
    for cell in (c for r in rows for c in r):
        assert not cell.startswith(("=", "+", "@", "\t")), cell
        assert not (cell.startswith("-") and not _is_number(cell)), cell


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text)) or True
    except ValueError:
        return False


# ------------------------------------------------------------------------------------ imports
BAD_VALUES = {
    "seed beyond int64": ("seed", "18446744073709551616", "beyond the 64-bit integer range"),
    "huge episode": ("episode", "9" * 30, "beyond the 64-bit integer range"),
    "unknown env": ("env", "NoSuchEnv-v9", "NoSuchEnv-v9"),
    "negative alpha": ("alpha", "-5", r"column alpha, row 2: -5.0 is not in \(0, 1\]"),
    "huge gamma": ("gamma", "1e300", r"column gamma, row 2: 1e\+300 is not in \[0, 1\]"),
    "epsilon 7": ("epsilon", "7", r"column epsilon, row 2: 7.0 is not in \[0, 1\]"),
    "negative world_rev": ("world_rev", "-5", "column world_rev, row 2: -5 is not >= 0"),
    "negative seed": ("seed", "-1", "column seed, row 2: -1 is not in 0"),
}


@pytest.mark.parametrize("case", list(BAD_VALUES))
def test_imported_values_are_held_to_training_bounds(store: RunStore, case: str) -> None:
    column, value, message = BAD_VALUES[case]
    text = _exported(store).replace("good,", "other,")
    rows = text.count("\n") - 1
    bad = _set(text, column, value, row=1) if column != "env" else text.replace("CliffWalking-v1", value)
    with pytest.raises(TableFileError, match=message) as err:
        transfer.import_csv(store, bad.encode())
    assert "\n" not in str(err.value) and len(str(err.value)) < 400
    assert [r.run_id for r in store.list_runs()] == ["good"]
    assert transfer.import_csv(store, text.encode()) == ["other"]  # the good file still imports
    assert store.get_run("other").episodes_done * SMALL.seeds == rows


def test_an_over_long_line_is_refused_in_bounded_memory(store: RunStore) -> None:
    text = _exported(store).replace("good,", "other,")
    header, first, rest = text.split("\n", 2)
    giant = header + "\n" + first + "," * (MAX_LINE_BYTES + 10) + "\n" + rest
    with pytest.raises(TableFileError, match=f"line 2 is longer than {MAX_LINE_BYTES} bytes"):
        transfer.import_csv(store, giant.encode())
    many_fields = header + "," * 5000 + "\n" + first + "\n"
    with pytest.raises(TableFileError, match="line 1 is longer"):
        transfer.import_csv(store, many_fields.encode())
    quoted = header + "\n" + first.replace("other", '"oth\ner"', 1) + "\n"
    with pytest.raises(TableFileError, match="spans lines"):
        transfer.import_csv(store, quoted.encode())
    assert [r.run_id for r in store.list_runs()] == ["good"]


def test_import_parses_in_batches_and_writes_one_transaction(store: RunStore, db: Path) -> None:
    text = _exported(store)
    many = "".join(
        text.replace("good,", f"r{i},") if i == 0 else text.replace("good,", f"r{i},").split("\n", 1)[1]
        for i in range(3)
    )
    batches = list(episode_batches(many.encode(), batch_rows=7))
    assert [len(b["seed"]) for _, b in batches][:2] == [7, 7] and batches[1][0] == 9  # line of row 8
    assert sum(len(b["seed"]) for _, b in batches) == 3 * SMALL.seeds * SMALL.episodes
    broken = many.replace("r2,CliffWalking-v1,q,1,29,", "r2,CliffWalking-v1,q,1,nope,")
    with pytest.raises(TableFileError, match="column episode, row .*'nope' is not an integer"):
        transfer.import_csv(store, broken.encode())  # r0 and r1 were written before r2 broke
    assert [r.run_id for r in store.list_runs()] == ["good"]
    assert transfer.import_csv(store, io.BytesIO(many.encode())) == ["r0", "r1", "r2"]  # a file object
    assert transfer.episodes_csv(store, ["r1"]) == text.replace("good,", "r1,")


# --------------------------------------------------------------------------------- bounded reads
def test_export_streams_batches_of_the_store(store: RunStore, tmp_path: Path) -> None:
    text = _exported(store)
    batches = list(store.iter_episodes(["good"], batch_rows=8))
    assert [len(b["seed"]) for b in batches] == [8] * 7 + [4]
    chunks = list(transfer.episodes_csv_chunks(store, ["good"]))
    assert len(chunks) > 1 and "".join(chunks) == text
    transfer.export_runs(store, ["good"], tmp_path / "out.csv")
    assert (tmp_path / "out.csv").read_text() == text


def test_overlay_reads_bin_means_not_rows(store: RunStore) -> None:
    config = TrainConfig(episodes=95, seeds=3)
    saving.train_and_save(config, store, "long")
    full = catalog.load_histories(store, ["long"])["long"]
    stride = catalog.overlay_stride([(95, 3), (40, 1)], max_points=10)
    history = catalog.overlay_history(store, "long", stride)
    assert stride == 10 and history.n == 9  # whole bins of 10 episodes only
    reference = full.returns[:, :90].reshape(3, 9, 10).mean(axis=2)  # numpy, bin by bin
    np.testing.assert_allclose(history.returns[:, : history.n], reference)
    np.testing.assert_allclose(history.epsilon[:9], full.epsilon[:90].reshape(9, 10).mean(axis=1))
    assert catalog.overlay_stride([(95, 3)], max_points=1000) == 1
    assert catalog.overlay_stride([(2000, 1000)]) == 10  # 1,000 seeds: 200 points each, 200,000 values
    assert catalog.overlay_stride([]) == 1
    same = catalog.overlay_history(store, "long", 1)
    assert np.array_equal(same.returns[:, : same.n], full.returns[:, : full.n])


def test_a_download_is_built_chunk_by_chunk(store: RunStore) -> None:
    text = _exported(store)
    assert transfer.episodes_csv_file(store, ["good"]).read() == text.encode()


# ------------------------------------------------------------------------ sessions own their runs
LONG = TrainConfig(episodes=1_000_000)


def test_a_run_is_controlled_only_with_its_capability() -> None:
    manager = RunManager()
    mine = manager.start(LONG, throttle=100)
    try:
        assert len(mine.token) >= 24 and mine.run_id not in mine.token
        assert manager.owns(mine.run_id, [mine.token]) and not manager.owns(mine.run_id, ["guess", mine.run_id])
        with pytest.raises(NotOwnerError, match="read-only here"):
            manager.control(mine.run_id, mine.run_id)  # the bare id is not a capability
        with pytest.raises(NotOwnerError):
            manager.remove(mine.run_id, "")
        assert manager.get(mine.run_id).status == "running"
        assert manager.control(mine.run_id, mine.token) is mine
        manager.remove(mine.run_id, mine.token)
        assert manager.get(mine.run_id) is None
    finally:
        manager.stop_all()


def test_a_session_gets_only_its_share_and_slots_count() -> None:
    manager = RunManager(max_active=4, max_per_session=2)
    a_tokens: list[str] = []
    try:
        for _ in range(2):
            a_tokens.append(manager.start(LONG, throttle=100, session=a_tokens).token)
        with pytest.raises(CapacityError, match="this session already trains 2"):
            manager.start(LONG, throttle=100, session=a_tokens)
        assert manager.free_slots(a_tokens) == 0 and manager.free_slots([]) == 2
        b_slot = manager.take_slot("β sweep", session=[])  # session B: a sweep and a run
        b_run = manager.start(LONG, throttle=100, session=[b_slot.token])
        with pytest.raises(CapacityError, match="this server's cap is 4"):
            manager.take_slot("fine-tuning", session=[])
        b_slot.release()
        assert manager.free_slots([b_run.token]) == 1
        manager.control(b_run.run_id, b_run.token).stop()  # a stopping run frees its slot at once
        assert manager.free_slots([]) == 2
    finally:
        manager.stop_all()


def test_shutdown_leaves_runs_interrupted_saved_and_continuable(store: RunStore) -> None:
    config = TrainConfig(episodes=400, seeds=2)
    manager = RunManager(store=store)
    live = manager.start(config, run_id="cut", throttle=400)
    slot = manager.take_slot("β sweep")
    while store.get_run("cut").episodes_done < 40:
        live.join(0.02)
    manager.shutdown()
    assert not live.alive and slot.revoked
    record = store.get_run("cut")
    assert record.status == "interrupted" and record.error is None
    assert 40 <= record.episodes_done < config.episodes
    assert len(store.episodes(["cut"])["seed"]) == record.episodes_done * config.seeds
    with pytest.raises(CapacityError, match="shutting down"):
        manager.start(config)
    again = RunManager(store=store).continue_run("cut")
    again.join(60)
    assert store.get_run("cut").status == "done"
    reference = train(config, run_id="cut")  # uninterrupted, in this test
    assert transfer.episodes_csv(store, ["cut"]) == to_csv_text(EPISODE_COLUMNS, reference.episode_table())


def test_a_run_that_ended_in_error_with_a_saved_state_continues(store: RunStore) -> None:
    config = TrainConfig(episodes=300, seeds=2)
    chunks = []

    def disk_full(done: int, total: int) -> bool:
        chunks.append(done)
        if len(chunks) == 3:
            raise StoreError("run store x: the disk is full; earlier chunks are safe")
        return True

    with pytest.raises(StoreError):
        saving.train_and_save(config, store, "failed", on_progress=disk_full)
    assert store.get_run("failed").status == "error"
    live = RunManager(store=store).continue_run("failed")
    live.join(60)
    assert store.get_run("failed").status == "done"
    reference = train(config, run_id="failed")
    assert transfer.episodes_csv(store, ["failed"]) == to_csv_text(EPISODE_COLUMNS, reference.episode_table())


# ------------------------------------------------------------------------------------ the CLI
def _cli(*argv: str, capsys: pytest.CaptureFixture) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("bad", ["a\nb", "x" * 100_000, "a\x1b[31mred", '=HYPERLINK("x")'])
def test_train_refuses_an_unsafe_run_id_in_one_line(tmp_path: Path, bad: str, capsys: pytest.CaptureFixture) -> None:
    code, out, err = _cli("train", "--episodes", "3", "--out", str(tmp_path / "e.csv"), "--run-id", bad, capsys=capsys)
    assert code == 2 and out == "" and err.count("\n") == 1 and len(err) < 300 and "\x1b" not in err
    assert err.startswith("rlinf train: error: run id ") and "is not a plain name" in err
    assert list(tmp_path.iterdir()) == []


def test_goals_refuses_a_huge_seed_count_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code, out, err = _cli("goals", "--seeds", "100000000", "--out", str(tmp_path / "g.csv"), capsys=capsys)
    assert (code, out) == (2, "") and err == "rlinf goals: error: seeds must be in 1..1,000, got 100000000\n"


def test_an_import_with_an_int_beyond_int64_is_one_line(
    store: RunStore, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = tmp_path / "big.csv"
    path.write_text(_set(_exported(store).replace("good,", "other,"), "seed", "18446744073709551616"))
    code, out, err = _cli("runs", "import", str(path), capsys=capsys)
    assert (code, out) == (2, "")
    assert err == "rlinf runs: error: column seed, row 2: '18446744073709551616' is beyond the 64-bit integer range\n"


def test_runs_continue_trains_a_stopped_run_to_its_end(store: RunStore, capsys: pytest.CaptureFixture) -> None:
    config = TrainConfig(episodes=200, seeds=2)
    saving.train_and_save(config, store, "half", on_progress=lambda done, _: done < 100)
    assert store.get_run("half").status == "stopped"
    code, out, err = _cli("runs", "continue", "half", capsys=capsys)
    assert (code, out) == (0, "half: done at 200/200 episodes per seed; saved to the run store\n")
    reference = train(config, run_id="half")
    assert transfer.episodes_csv(store, ["half"]) == to_csv_text(EPISODE_COLUMNS, reference.episode_table())
    code, out, err = _cli("runs", "continue", "half", capsys=capsys)
    assert code == 2 and err == (
        "rlinf runs: error: run 'half' is done: only interrupted, stopped or error runs can be continued\n"
    )


def test_train_out_is_written_a_block_of_seeds_at_a_time() -> None:
    run = train(TrainConfig(seeds=5, episodes=40))
    blocks = list(seed_blocks(run, rows=80))  # two seeds a block
    assert [len(b["seed"]) for b in blocks] == [80, 80, 40]
    assert "".join(csv_chunks(EPISODE_COLUMNS, blocks)) == to_csv_text(EPISODE_COLUMNS, run.episode_table())


def test_an_import_of_too_many_runs_is_refused_quickly(store: RunStore) -> None:
    text = _exported(store)
    header, first = text.splitlines()[:2]
    rows = [first.replace("good,", f"r{i},", 1) for i in range(transfer.MAX_IMPORT_RUNS + 1)]
    with pytest.raises(TableFileError, match="more than 1,000 runs"):
        transfer.import_csv(store, ("\n".join([header, *rows]) + "\n").encode())
    assert [r.run_id for r in store.list_runs()] == ["good"]


def test_a_stopped_run_still_held_is_continued_only_by_its_own_session(store: RunStore) -> None:
    """Another session's Continue would take over a run that still sits in its owner's table
    (the owner's row would turn read-only); once the owner removes it, anyone may continue it."""
    manager = RunManager(store=store)
    live = manager.start(TrainConfig(episodes=100_000, seeds=1), run_id="held", throttle=200)
    live.join(0.3)
    live.stop()
    live.join(10)
    with pytest.raises(NotOwnerError, match="belongs to the session that started it"):
        manager.continue_run("held", session=["someone else's token"])
    assert manager.get("held") is live and manager.owns("held", [live.token])  # the owner keeps control
    again = manager.continue_run("held", session=[live.token])
    again.stop()
    again.join(10)
    manager.remove("held", again.token)
    other = manager.continue_run("held", session=["a new session"])  # nobody holds it now
    assert other.status in ("running", "done", "stopped")
    other.stop()
    other.join(10)
