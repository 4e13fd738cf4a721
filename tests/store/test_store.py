"""The run store against real SQLite files: round trips, concurrency, kills and broken disks."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rlinf.core.events import Event
from rlinf.store.owners import owner_alive, process_owner
from rlinf.store.runstore import (
    ROW_COLUMNS,
    DuplicateRow,
    RunRecord,
    RunStore,
    StoreError,
)
from tests.unprivileged import run_unprivileged

ROOT = Path(__file__).resolve().parents[2]
TESTS = Path(__file__).resolve().parent
CHILD_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)])}
K, S, A = 3, 48, 4  # seeds, states, actions
EPS = 10  # episodes per chunk
CONTRACT = ("run_id", "env", "algo") + ROW_COLUMNS


def config(n_seeds: int = K, **extra) -> dict:
    return {
        "env": "CliffWalking-v1",
        "algo": "soft_q",
        "seeds": n_seeds,
        "seed": 0,
        "episodes": 1000,
        "beta": 2.0,
        **extra,
    }


def chunk(k: int, n_seeds: int = K, eps: int = EPS, beta: bool = True) -> dict:
    """The k-th chunk: rows for episodes [k*eps, (k+1)*eps) of every seed, plus state arrays."""
    rng = np.random.default_rng(k)
    n = n_seeds * eps
    rows = {
        "seed": np.repeat(np.arange(n_seeds), eps),
        "episode": np.tile(np.arange(k * eps, (k + 1) * eps), n_seeds),
        "return": rng.normal(-50, 10, n),
        "length": rng.integers(13, 200, n),
        "truncated": rng.random(n) < 0.1,
        "epsilon": np.full(n, 0.1),
        "beta": np.full(n, 2.0) if beta else None,
        "alpha": np.full(n, 0.5),
        "gamma": np.full(n, 0.99),
        "entropy": rng.random(n),
        "world_rev": np.full(n, k // 2),
    }
    state = {
        "q": rng.normal(size=(n_seeds, S, A)),
        "rng": rng.integers(0, 2**64 - 1, size=(n_seeds, 4), dtype=np.uint64),
        "visits": rng.integers(0, 10**6, size=(n_seeds, S)),
    }
    return {"rows": rows, **state, "episodes_done": (k + 1) * eps}


def append(store: RunStore, run_id: str, k: int, **kw) -> dict:
    c = chunk(k, **kw)
    store.append_chunk(run_id, c["rows"], q=c["q"], rng=c["rng"], visits=c["visits"], episodes_done=c["episodes_done"])
    return c


def count_rows(path: Path, run_id: str | None = None) -> int:
    with contextlib.closing(sqlite3.connect(path)) as conn:
        if run_id is None:
            return conn.execute("SELECT count(*) FROM episodes").fetchone()[0]
        sql = "SELECT count(*) FROM episodes WHERE run_id = ?"
        return conn.execute(sql, (run_id,)).fetchone()[0]


def child(code: str, *args: str, **kw) -> subprocess.Popen:
    """A python process running ``code`` with rlinf and these test helpers importable."""
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        env=CHILD_ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def read_line(proc: subprocess.Popen, timeout: float = 120.0) -> str:
    """The child's next stdout line, failing with its stderr if it dies or hangs first."""
    result: list[str] = []
    reader = threading.Thread(target=lambda: result.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if not result or not result[0]:
        proc.kill()
        pytest.fail(f"child gave no line; stderr:\n{proc.stderr.read()}")
    return result[0].strip()


@pytest.fixture
def path(tmp_path: Path) -> Path:
    return tmp_path / "data" / "runs.sqlite"


@pytest.fixture
def store(path: Path):
    with RunStore(path) as s:
        yield s


# ------------------------------------------------------------------- round trip
def test_schema_wal_and_version(store: RunStore, path: Path) -> None:
    with contextlib.closing(sqlite3.connect(path)) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert conn.execute("PRAGMA user_version").fetchone()[0] == 1
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"runs", "episodes", "events", "state"} <= tables


def test_chunks_round_trip(store: RunStore) -> None:
    store.create_run("r1", config(), label="first")
    chunks = []
    for k in range(3):
        c = chunk(k)
        events = [
            Event(k * EPS, "beta", 0.5 + k),
            Event(k * EPS + 3, "edit", f"edit-{k}"),
        ]
        store.append_chunk(
            "r1", c["rows"], q=c["q"], rng=c["rng"], visits=c["visits"], episodes_done=c["episodes_done"], events=events
        )
        chunks.append(c)

    got = store.episodes(["r1"])
    assert tuple(got) == CONTRACT
    expected = {name: np.concatenate([c["rows"][name] for c in chunks]) for name in ROW_COLUMNS}
    order = np.lexsort((expected["episode"], expected["seed"]))
    for name in ROW_COLUMNS:
        np.testing.assert_array_equal(got[name], expected[name][order].astype(got[name].dtype))
    assert got["seed"].dtype == np.int64 and got["return"].dtype == np.float64
    assert set(got["run_id"]) == {"r1"} and set(got["env"]) == {"CliffWalking-v1"}
    assert set(got["algo"]) == {"soft_q"} and len(got["run_id"]) == 3 * K * EPS

    assert store.events("r1")[:2] == [
        Event(0, "beta", 0.5),
        Event(3, "edit", "edit-0"),
    ]
    assert len(store.events("r1")) == 6

    state = store.load_state("r1")
    last = chunks[-1]
    for name in ("q", "rng", "visits"):
        assert getattr(state, name).dtype == last[name].dtype
        assert getattr(state, name).tobytes() == last[name].tobytes()
        assert getattr(state, name).shape == last[name].shape
    state.q[0, 0, 0] = 1.0  # arrays handed out are writable copies
    assert state.episodes_done == 3 * EPS

    run = store.get_run("r1")
    assert isinstance(run, RunRecord)
    assert (run.label, run.status, run.episodes_done, run.env, run.algo) == (
        "first",
        "running",
        3 * EPS,
        "CliffWalking-v1",
        "soft_q",
    )
    assert run.config == config() and run.error is None
    assert run.created <= run.updated and run.created.tzinfo is not None
    assert run.owner == process_owner()


def test_special_floats_are_bit_exact_and_missing_beta_is_nan(store: RunStore) -> None:
    store.create_run("q-learn", config(algo="q_learning"))
    c = chunk(0, beta=False)
    c["q"][0, :4, 0] = [np.inf, -np.inf, -0.0, 5e-324]
    c["q"][1, 0, 0] = np.float64("nan")
    store.append_chunk("q-learn", c["rows"], q=c["q"], rng=c["rng"], visits=c["visits"], episodes_done=EPS)
    assert store.load_state("q-learn").q.tobytes() == c["q"].tobytes()
    assert np.isnan(store.episodes(["q-learn"])["beta"]).all()


def test_seeds_above_2_53_read_back_exactly(store: RunStore) -> None:
    """Seeds go up to 2**62; float64 holds integers exactly only to 2**53, so reading rows back
    through a float array turned 2**53 + 1 into 2**53 and merged neighbouring seeds."""
    seeds = [2**53 + 1, 2**62 - 1, 2**62]
    store.create_run("big", config(n_seeds=3, seed=2**62 - 2))
    c = chunk(0)
    c["rows"]["seed"] = np.repeat(np.array(seeds, dtype=np.int64), EPS)
    store.append_chunk("big", c["rows"], q=c["q"], rng=c["rng"], visits=c["visits"], episodes_done=EPS)
    want = np.repeat(np.array(seeds, dtype=np.int64), EPS)
    got = store.episodes(["big"])
    assert got["seed"].dtype == np.int64 and got["seed"].tolist() == want.tolist()
    batches = list(store.iter_episodes(["big"], batch_rows=7))
    assert np.concatenate([b["seed"] for b in batches]).tolist() == want.tolist()
    bins = store.episode_bins("big", 5)
    assert bins["seed"].tolist() == [s for s in seeds for _ in range(2)]
    assert bins["bin"].tolist() == [0, 1] * 3
    np.testing.assert_allclose(bins["return"][:2], [c["rows"]["return"][:5].mean(), c["rows"]["return"][5:10].mean()])


def test_episodes_follow_the_given_run_order(store: RunStore) -> None:
    store.create_run("a", config())
    store.create_run("b", config(algo="q_learning", seeds=2))
    append(store, "a", 0)
    append(store, "b", 0, n_seeds=2)
    got = store.episodes(["b", "a", "b"])
    assert list(dict.fromkeys(got["run_id"])) == ["b", "a"]
    assert list(got["algo"][: 2 * EPS]) == ["q_learning"] * (2 * EPS)
    empty = store.episodes([])
    assert tuple(empty) == CONTRACT and all(len(v) == 0 for v in empty.values())
    with pytest.raises(KeyError, match="nope"):
        store.episodes(["a", "nope"])


def test_state_is_none_before_the_first_chunk(store: RunStore) -> None:
    store.create_run("r", config())
    assert store.load_state("r") is None
    assert store.events("r") == []
    with pytest.raises(KeyError, match="ghost"):
        store.load_state("ghost")


def test_duplicate_run_id_is_refused(store: RunStore) -> None:
    store.create_run("r", config())
    with pytest.raises(ValueError, match="'r' already exists"):
        store.create_run("r", config(), label="again")
    assert store.get_run("r").label == ""


def test_config_must_name_the_run(store: RunStore) -> None:
    with pytest.raises(ValueError, match="lacks seeds"):
        store.create_run("r", {"env": "x", "algo": "y", "seed": 0, "episodes": 1})
    with pytest.raises(ValueError, match="JSON"):
        store.create_run("r", config(fn=object()))
    assert store.list_runs() == []


def test_list_get_rename_status_delete(store: RunStore, path: Path) -> None:
    for run_id in ("a", "b", "c"):
        store.create_run(run_id, config())
        append(store, run_id, 0)
        c = chunk(1)
        store.append_chunk(
            run_id,
            c["rows"],
            q=c["q"],
            rng=c["rng"],
            visits=c["visits"],
            episodes_done=2 * EPS,
            events=[Event(12, "alpha", 0.1)],
        )
    assert [r.run_id for r in store.list_runs()] == ["a", "b", "c"]

    store.rename("b", "β = 2, slippery")
    store.set_status("c", "error", "diverged: Q is NaN")
    assert store.get_run("b").label == "β = 2, slippery"
    assert (store.get_run("c").status, store.get_run("c").error) == ("error", "diverged: Q is NaN")
    with pytest.raises(ValueError, match="unknown run status"):
        store.set_status("a", "sleeping")
    for call in (lambda: store.get_run("x"), lambda: store.rename("x", "l"), lambda: store.set_status("x", "done")):
        with pytest.raises(KeyError, match="no run 'x'"):
            call()

    assert store.delete(["a", "c", "missing", "a"]) == 2
    assert [r.run_id for r in store.list_runs()] == ["b"]
    assert count_rows(path) == count_rows(path, "b") == 2 * K * EPS
    with contextlib.closing(sqlite3.connect(path)) as conn:  # the cascade reached every table
        for table in ("events", "state"):
            sql = f"SELECT count(*) FROM {table} WHERE run_id != 'b'"
            assert conn.execute(sql).fetchone() == (0,)


def test_failed_chunk_writes_nothing(store: RunStore, path: Path) -> None:
    store.create_run("r", config())
    first = append(store, "r", 0)
    bad = chunk(1)
    bad["rows"]["episode"][-1] = 0  # collides with a stored row, after valid new rows
    with pytest.raises(ValueError, match="seed 2 episode 0 twice"):
        store.append_chunk(
            "r",
            bad["rows"],
            q=bad["q"],
            rng=bad["rng"],
            visits=bad["visits"],
            episodes_done=2 * EPS,
            events=[Event(10, "beta", 9)],
        )
    assert count_rows(path, "r") == K * EPS
    assert store.get_run("r").episodes_done == EPS
    assert store.events("r") == []
    assert store.load_state("r").q.tobytes() == first["q"].tobytes()

    with pytest.raises(KeyError, match="no run 'ghost'"):
        append(store, "ghost", 0)
    with pytest.raises(ValueError, match="differ in length"):
        store.append_chunk(
            "r", {**bad["rows"], "gamma": np.ones(2)}, q=bad["q"], rng=bad["rng"], visits=bad["visits"], episodes_done=1
        )
    with pytest.raises(ValueError, match="must hold integers"):
        store.append_chunk(
            "r",
            {**bad["rows"], "seed": bad["rows"]["seed"] + 0.5},
            q=bad["q"],
            rng=bad["rng"],
            visits=bad["visits"],
            episodes_done=1,
        )
    with pytest.raises(ValueError, match="missing"):
        store.append_chunk(
            "r", {"seed": np.arange(3)}, q=bad["q"], rng=bad["rng"], visits=bad["visits"], episodes_done=1
        )
    with pytest.raises(ValueError, match="numeric"):
        store.append_chunk(
            "r", bad["rows"], q=bad["q"].astype(object), rng=bad["rng"], visits=bad["visits"], episodes_done=1
        )


def test_a_chunk_without_episodes_saves_only_state(store: RunStore, path: Path) -> None:
    store.create_run("r", config())
    append(store, "r", 0)
    c = chunk(1)
    empty = {"seed": np.zeros(0), "episode": np.zeros(0), "gamma": np.zeros(0)}
    store.append_chunk(
        "r",
        empty,
        q=c["q"],
        rng=c["rng"],
        visits=c["visits"],
        episodes_done=EPS,
        events=[Event(EPS, "beta", np.float64(3.0))],
    )
    assert count_rows(path, "r") == K * EPS
    assert store.load_state("r").q.tobytes() == c["q"].tobytes()
    assert store.events("r") == [Event(EPS, "beta", 3.0)]


def _import(store: RunStore, runs: list[tuple[str, dict]], fail_after: int | None = None) -> list[str]:
    """Import (run_id, rows) pairs the way the run library does; raise after ``fail_after`` runs."""

    def feed(imp) -> list[str]:
        for i, (run_id, rows) in enumerate(runs):
            if i == fail_after:
                raise RuntimeError("the file broke off here")
            imp.create(run_id, config(), label="csv")
            imp.add_rows(run_id, rows)
            spans = imp.seed_spans(run_id)
            imp.finish(run_id, config(seeds=len(spans), episodes=spans[0][1]), spans[0][1])
        return [run_id for run_id, _ in runs]

    return store.import_runs(feed)


def test_import_runs_is_one_transaction(store: RunStore, path: Path) -> None:
    rows = chunk(0)["rows"]
    assert _import(store, [("imp", rows), ("imp2", chunk(1)["rows"])]) == ["imp", "imp2"]
    run = store.get_run("imp")
    assert (run.status, run.label, run.episodes_done, run.owner) == ("imported", "csv", EPS, None)
    assert (run.config["seeds"], run.config["episodes"]) == (K, EPS)
    np.testing.assert_array_equal(store.episodes(["imp"])["entropy"], rows["entropy"])
    assert store.load_state("imp") is None

    with pytest.raises(RuntimeError, match="broke off"):  # the first run of three was written
        _import(store, [("a", rows), ("b", rows), ("c", rows)], fail_after=1)
    assert [r.run_id for r in store.list_runs()] == ["imp", "imp2"] and count_rows(path) == 2 * K * EPS

    dup = chunk(0)["rows"]
    dup["episode"][5] = dup["episode"][4]  # seed 0 has episode 4 twice
    with pytest.raises(DuplicateRow, match="seed 0 episode 4 twice") as err:
        _import(store, [("ok", rows), ("dup", dup)])
    assert err.value.index == 5
    assert [r.run_id for r in store.list_runs()] == ["imp", "imp2"] and count_rows(path) == 2 * K * EPS
    with pytest.raises(ValueError, match="already exists"):
        _import(store, [("imp", rows)])


CHILD_KILLED_IMPORT = """
    import os, signal, sys
    from rlinf.store.runstore import RunStore
    from test_store import chunk, config
    store = RunStore(sys.argv[1])

    def feed(imp):
        for i in range(10):
            imp.create(f"run{i}", config())
            imp.add_rows(f"run{i}", chunk(0)["rows"])
            if i == 3:
                os.kill(os.getpid(), signal.SIGKILL)

    store.import_runs(feed)
"""


def test_an_import_killed_midway_leaves_nothing(path: Path) -> None:
    RunStore(path).close()
    proc = child(CHILD_KILLED_IMPORT, str(path))
    assert proc.wait(60) == -signal.SIGKILL
    with RunStore(path) as store:
        assert store.list_runs() == [] and count_rows(path) == 0


def test_default_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("RLINF_DB", str(tmp_path / "elsewhere.sqlite"))
    assert RunStore.default_path() == tmp_path / "elsewhere.sqlite"
    monkeypatch.delenv("RLINF_DB")
    default = RunStore.default_path()
    assert default.name == "runs.sqlite" and "rlinf" in default.parts


# ------------------------------------------------------------------ concurrency
CHILD_WRITER = """
    import sys
    from rlinf.store.runstore import RunStore
    from test_store import append, config
    store = RunStore(sys.argv[1])
    store.create_run("proc", config())
    print("ready", flush=True)
    for k in range(50):
        append(store, "proc", k)
    print("done", flush=True)
"""


def test_threads_and_a_process_write_while_a_thread_reads(path: Path) -> None:
    store = RunStore(path)
    proc = child(CHILD_WRITER, str(path))
    assert read_line(proc) == "ready"
    errors: list[BaseException] = []
    writers_done = threading.Event()
    read_while_writing = threading.Event()  # the reader has read 4 times while writers were mid-way
    reads = []

    def write(run_id: str) -> None:
        try:
            store.create_run(run_id, config())
            for k in range(50):
                append(store, run_id, k)
                if k == 25:  # wait (on an event, not a clock) until reads overlap the writes
                    assert read_while_writing.wait(60), "the reader never read"
        except BaseException as exc:
            errors.append(exc)

    def read() -> None:
        try:
            while not writers_done.is_set():
                runs = store.list_runs()
                got = store.episodes([r.run_id for r in runs])
                ids, counts = np.unique(got["run_id"].astype(str), return_counts=True)
                assert (counts % (K * EPS) == 0).all(), "a chunk was half visible"
                for r in runs:
                    store.load_state(r.run_id)
                reads.append(len(ids))
                if len(reads) >= 4:
                    read_while_writing.set()
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(f"t{i}",)) for i in range(4)]
    reader = threading.Thread(target=read)
    for t in [reader, *threads]:
        t.start()
    for t in threads:
        t.join(120)
    assert read_line(proc) == "done"
    writers_done.set()
    reader.join(60)
    assert proc.wait(60) == 0, proc.stderr.read()
    assert not errors, errors
    assert len(reads) > 3

    for run_id in ("t0", "t1", "t2", "t3", "proc"):
        assert store.get_run(run_id).episodes_done == 50 * EPS
        assert count_rows(path, run_id) == 50 * K * EPS
        assert store.load_state(run_id).rng.tobytes() == chunk(49)["rng"].tobytes()
    store.close()


def test_finished_threads_do_not_leak_connections(store: RunStore) -> None:
    def open_files() -> int:
        return len(os.listdir("/proc/self/fd"))

    store.create_run("r", config())
    for _ in range(3):  # warm up: the WAL index and first connections
        threading.Thread(target=store.list_runs).start()
    time.sleep(0.2)
    before = open_files()
    for _ in range(30):
        t = threading.Thread(target=store.episodes, args=(["r"],))
        t.start()
        t.join()
    assert open_files() <= before + 2


def test_write_waits_for_a_held_lock_then_gives_a_clear_error(path: Path) -> None:
    store = RunStore(path)
    store.create_run("r", config())
    blocker = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    blocker.execute("BEGIN IMMEDIATE")
    threading.Timer(0.3, blocker.execute, args=("COMMIT",)).start()
    append(store, "r", 0)  # waited for the 0.3 s lock instead of failing
    assert count_rows(path, "r") == K * EPS

    impatient = RunStore(path, timeout=0.3)
    blocker.execute("BEGIN IMMEDIATE")
    try:
        with pytest.raises(StoreError, match="stayed locked by another program") as err:
            append(impatient, "r", 1)
        assert "\n" not in str(err.value)
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()
    append(impatient, "r", 1)
    assert count_rows(path, "r") == 2 * K * EPS


# --------------------------------------------------------- kills and owners
CHILD_VICTIM = """
    import sys, time
    from rlinf.store.runstore import RunStore
    from test_store import append, config
    store = RunStore(sys.argv[1])
    store.create_run("victim", config())
    for k in range(100_000):
        append(store, "victim", k)
        print(k, flush=True)
        time.sleep(0.002)
"""


def test_sigkill_mid_run_keeps_committed_chunks_and_is_marked_interrupted(path: Path) -> None:
    proc = child(CHILD_VICTIM, str(path))
    reported = [int(read_line(proc)) for _ in range(8)]
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert reported == list(range(8))

    store = RunStore(path)
    run = store.get_run("victim")
    assert run.status == "running"
    assert run.episodes_done >= 8 * EPS  # every reported commit, maybe one more
    assert count_rows(path, "victim") == run.episodes_done * K
    assert store.load_state("victim").episodes_done == run.episodes_done
    with contextlib.closing(sqlite3.connect(path)) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)

    assert store.mark_interrupted() == ["victim"]
    assert store.get_run("victim").status == "interrupted"
    assert store.mark_interrupted() == []
    store.set_status("victim", "running")  # continuing it here makes this process the owner
    assert store.get_run("victim").owner == process_owner()
    assert store.mark_interrupted() == []
    store.close()


CHILD_HOLDING = """
    import sys, time
    from rlinf.store.runstore import RunStore
    from test_store import append, config
    store = RunStore(sys.argv[1])
    store.create_run(sys.argv[2], config())
    append(store, sys.argv[2], 0)
    print("ready", flush=True)
    time.sleep(120)
"""
"""A process that writes run argv[2] into the store argv[1] and keeps it open."""


def test_a_run_owned_by_a_live_process_is_not_marked(path: Path) -> None:
    proc = child(CHILD_HOLDING, str(path), "live")
    try:
        assert read_line(proc) == "ready"
        store = RunStore(path)  # e.g. the dashboard starting while the CLI trains
        store.create_run("mine", config())
        assert store.mark_interrupted() == []
        assert store.get_run("live").status == "running"
    finally:
        proc.kill()
        proc.wait(30)
    assert store.mark_interrupted() == ["live"]
    assert store.get_run("mine").status == "running"
    store.close()


def test_owner_liveness_rule() -> None:
    me = process_owner()
    host, pid, token = me.split(":", 2)
    assert owner_alive(me)
    assert not owner_alive(f"{host}:{pid}:{token}x")  # our pid, but an earlier process
    if token:
        parent = os.getppid()
        assert owner_alive(f"{host}:{parent}:")  # no token recorded: the pid decides
        assert not owner_alive(f"{host}:{parent}:0@{token.split('@')[-1]}")  # pid reused
    done = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
    )
    assert not owner_alive(f"{host}:{done.stdout.strip()}:")
    assert owner_alive(f"not-{socket.gethostname()}:1:123")  # another host: cannot tell
    assert not owner_alive(None) and not owner_alive("garbage") and not owner_alive(f"{host}:0:")


# ----------------------------------------------------------- broken disks
CHILD_OPEN = """
    import os, sys
    from rlinf.store.runstore import RunStore, StoreError
    probe = sys.argv[2]
    try:
        open(probe, "a").close()
        sys.exit(77)  # permissions are not enforced for this user: nothing to test
    except PermissionError:
        pass
    try:
        store = RunStore(sys.argv[1])
        runs = store.list_runs()
        rows = sum(len(b["seed"]) for b in store.iter_episodes([r.run_id for r in runs]))
        from rlinf.store import catalog  # what `runs list` prints
        assert catalog.list_text(catalog.open_store(sys.argv[1])).splitlines()[1].startswith("r ")
        store.rename(runs[0].run_id, "renamed")
    except StoreError as exc:
        listed = "listed " + ",".join(r.run_id for r in runs) + f" with {rows} rows; " if "rows" in dir() else ""
        print(listed + str(exc))
    else:
        print("opened")
"""


def _open_without_write_permission(db: Path, probe: Path) -> str:
    """Open ``db`` in a process whose file permissions hold even if we are root."""
    return run_unprivileged(CHILD_OPEN, str(db), str(probe), env=CHILD_ENV).stdout.strip()


def test_read_only_file_reads_and_refuses_writes_clearly(path: Path) -> None:
    with RunStore(path) as store:
        store.create_run("r", config())
        append(store, "r", 0)
    path.chmod(0o444)
    message = _open_without_write_permission(path, path)
    assert message.startswith("listed r with 30 rows; ")
    assert "read-only" in message and str(path) in message and "RLINF_DB" in message
    assert "\n" not in message


@pytest.mark.parametrize("existing", [False, True], ids=["new-file", "existing-file"])
def test_read_only_directory_gives_a_clear_error(path: Path, existing: bool) -> None:
    path.parent.mkdir(parents=True)
    if existing:
        RunStore(path).close()  # a clean close removes -wal and -shm, which cannot be remade
    path.parent.chmod(0o555)
    try:
        message = _open_without_write_permission(path, path.parent / "probe")
    finally:
        path.parent.chmod(0o755)
    assert str(path) in message and "writable" in message and "RLINF_DB" in message


def test_directory_that_cannot_exist_gives_a_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    with pytest.raises(StoreError, match="cannot create the run store directory .*RLINF_DB"):
        RunStore(blocker / "rlinf" / "runs.sqlite")
    with pytest.raises(StoreError, match="cannot open run store /proc/self/runs.sqlite"):
        RunStore("/proc/self/runs.sqlite")  # procfs: no user, not even root, can create files


def test_a_file_that_is_not_a_store_gives_a_clear_error(tmp_path: Path) -> None:
    junk = tmp_path / "notes.sqlite"
    junk.write_bytes(b"these are my notes, not a database\n" * 200)
    with pytest.raises(StoreError, match="is not a usable run store") as err:
        RunStore(junk)
    assert "\n" not in str(err.value)
    assert junk.read_bytes().startswith(b"these are my notes")


def test_newer_schema_is_refused(path: Path) -> None:
    RunStore(path).close()
    with contextlib.closing(sqlite3.connect(path)) as conn:
        conn.execute("PRAGMA user_version = 99")
        conn.commit()
    with pytest.raises(StoreError, match="schema 99, newer"):
        RunStore(path)


CHILD_DISK_FULL = """
    import os, resource, signal, sys
    from rlinf.store.runstore import RunStore, StoreError
    from test_store import append, chunk, config
    store = RunStore(sys.argv[1])
    store.create_run("r", config())
    for k in range(3):
        append(store, "r", k)
    # From here on no file may grow: enforced by the kernel for root too.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    limit = max(os.path.getsize(sys.argv[1]), os.path.getsize(sys.argv[1] + "-wal")) + 4096
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    try:
        append(store, "r", 3, eps=2000)
    except StoreError as exc:
        print(exc, flush=True)
    print(store.get_run("r").episodes_done, flush=True)
"""


def test_failed_write_on_a_full_disk_keeps_earlier_chunks(path: Path) -> None:
    proc = child(CHILD_DISK_FULL, str(path))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    message, done = out.strip().splitlines()
    assert message.startswith(f"run store {path}") and "earlier chunks are safe" in message
    assert int(done) == 3 * EPS
    with RunStore(path) as store:
        assert store.get_run("r").episodes_done == 3 * EPS
        assert count_rows(path, "r") == 3 * K * EPS
        assert store.load_state("r").q.tobytes() == chunk(2)["q"].tobytes()
        append(store, "r", 3)  # the store is fine once space is back


# ------------------------------------------------------------- removed file
@pytest.mark.parametrize("sidecars", [False, True], ids=["file", "file-wal-shm"])
def test_file_removed_while_open(path: Path, sidecars: bool) -> None:
    old = RunStore(path)
    old.create_run("r", config())
    append(old, "r", 0)
    for suffix in ("", "-wal", "-shm") if sidecars else ("",):
        Path(f"{path}{suffix}").unlink(missing_ok=True)

    assert [r.run_id for r in old.list_runs()] == ["r"]  # Linux keeps the unlinked file readable
    assert len(old.episodes(["r"])["seed"]) == K * EPS
    with pytest.raises(StoreError, match="was removed or replaced while in use"):
        append(old, "r", 1)  # it would vanish with the process: refused, not lost silently
    with pytest.raises(StoreError, match="still has it open"):
        RunStore(path)  # SQLite would mix the old file's -wal/-shm into a new one
    assert not path.exists()

    old.close()
    fresh = RunStore(path)  # the next open recreates an empty store
    assert fresh.list_runs() == []
    fresh.create_run("r", config())
    append(fresh, "r", 0)
    assert count_rows(path, "r") == K * EPS
    fresh.close()


def test_file_removed_while_another_process_has_it_open(path: Path) -> None:
    proc = child(CHILD_HOLDING, str(path), "held")
    try:
        assert read_line(proc) == "ready"
        path.unlink()
        with pytest.raises(StoreError, match="a process still has it open"):
            RunStore(path)
    finally:
        proc.kill()
        proc.wait(30)
    with RunStore(path) as fresh:  # the holder is gone: its leftovers are cleared
        assert fresh.list_runs() == []
        fresh.create_run("new", config())
        append(fresh, "new", 0)
    assert count_rows(path) == K * EPS


CHILD_PAUSED = """
    import sys
    from rlinf.store.runstore import RunStore
    from test_store import config
    store = RunStore(sys.argv[1])
    store.create_run("napper", config())
    store.set_status("napper", "running")
    store.set_status("napper", "paused")
    print("paused", flush=True)
"""


def test_a_paused_run_whose_process_is_gone_is_marked_interrupted(path: Path) -> None:
    proc = child(CHILD_PAUSED, str(path))
    assert read_line(proc).strip() == "paused"
    proc.wait(30)
    store = RunStore(path)
    assert store.get_run("napper").status == "paused"
    assert store.mark_interrupted() == ["napper"]
    assert store.get_run("napper").status == "interrupted"
    store.close()
