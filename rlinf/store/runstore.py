"""The run store: every run's config, per-episode rows, parameter events and latest state in SQLite.

Runs must survive page reloads, app restarts and killed processes, so each training chunk is
written in one transaction and a run can be continued from its stored state. Arrays are kept as
raw bytes with their dtype and shape; nothing read from the store is ever unpickled or executed.

Concurrency: one SQLite connection per thread (``threading.local``; ``check_same_thread=False``
only so :meth:`RunStore.close` can close them all), the database in WAL mode so readers never
wait for writers, every write inside ``BEGIN IMMEDIATE`` with a 5 s busy timeout and a bounded
retry, so trainer threads, a dashboard and a CLI process can share one file on one host.
``synchronous=NORMAL``: a killed process loses nothing committed; a power cut may lose the last
chunks, never half of one.

Interrupted runs: each run records its owner as ``host:pid:start-token``; a ``running`` run whose
owner process is gone (no such pid, a zombie, or the pid now belongs to a process with another
start time) is marked ``interrupted`` by :meth:`RunStore.mark_interrupted`. Runs owned by a live
process, or by another host (which we cannot check), are left alone.

Removed file: Linux keeps an unlinked open file alive, so a store whose file was deleted while
open keeps serving reads from the old copy, but refuses writes with a :class:`StoreError` (they
would be lost when the process ends). Opening the path again creates a fresh store once no
process still holds the removed file's ``-wal``/``-shm``; until then the open is refused, because
SQLite would mix the old and new files (https://sqlite.org/howtocorrupt.html#unlink). (If the
``-wal``/``-shm`` were deleted too while another process has the store open, nothing can tell:
do not delete a store that is in use.)

Read-only: a store whose file cannot be written is opened read-only, so listing, showing and
exporting work; every write then fails with a :class:`StoreError` saying so.

Q history: besides the latest state, :meth:`RunStore.append_chunk` keeps the mean Q over seeds
after the chunk (float64, raw bytes) in ``q_history``, at most :data:`MAX_Q_SNAPSHOTS` per run, so a
page can show the learner after episode k. When a run would exceed the bound, the interior snapshot
whose neighbours are closest on a log(1 + episode) axis is dropped: the first and the latest are
always kept, and early learning (where Q moves fastest) stays densely sampled while later chunks
are thinned. The table is additive (created IF NOT EXISTS on open; an older rlinf reads and writes
the file unchanged, it only records no history), so it does not bump :data:`SCHEMA_VERSION`; a
read-only file from before it reads as having no history.

Sizes: rows go in and out in batches of :data:`BATCH_ROWS` (:meth:`RunStore.iter_episodes`,
:meth:`RunStore.episode_bins`, :meth:`RunStore.import_runs`), so memory stays bounded whatever a
run's size; an import is one transaction, so a killed import leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import json
import operator
import os
import pathlib
import sqlite3
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from itertools import repeat
from typing import Any, TypeVar
from urllib.parse import quote

import numpy as np
import platformdirs

from rlinf.core.columns import EPISODE_COLUMNS, INTEGER_COLUMNS
from rlinf.core.errors import NotFound, UserError
from rlinf.core.events import Event
from rlinf.core.ids import IdError, check_run_id
from rlinf.store.owners import owner_alive, process_owner

try:
    import fcntl
except ImportError:  # Windows: no advisory locks, the sidecar checks are skipped.
    fcntl = None  # type: ignore[assignment]

SCHEMA_VERSION = 1
"""Stored in ``PRAGMA user_version``; a newer file is refused rather than misread."""

ROW_COLUMNS = EPISODE_COLUMNS[3:]
"""Per-(seed, episode) columns in CSV-contract order; ``run_id, env, algo`` come from the run."""

STATUSES = ("running", "paused", "done", "stopped", "interrupted", "error", "imported")
REQUIRED_CONFIG = ("env", "algo", "seeds", "seed", "episodes")

_RUN_COLUMNS = frozenset({"run_id", "env", "algo"})
_STATE_ARRAYS = ("q", "rng", "visits")
_BUSY_TIMEOUT_S = 5.0
BATCH_ROWS = 50_000
"""Rows moved between SQLite and numpy at a time."""
MAX_Q_SNAPSHOTS = 64
"""Q snapshots kept per run in ``q_history`` (see the module docstring for which)."""
_SHM_DMS_BYTE = 128  # SQLite holds a shared lock on this byte of -shm while the file is in use.

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS runs (
        run_id TEXT PRIMARY KEY NOT NULL,
        label TEXT NOT NULL DEFAULT '',
        config_json TEXT NOT NULL,
        status TEXT NOT NULL,
        error TEXT,
        episodes_done INTEGER NOT NULL DEFAULT 0,
        owner TEXT,
        created REAL NOT NULL,
        updated REAL NOT NULL)""",
    "CREATE INDEX IF NOT EXISTS runs_by_status ON runs(status)",
    """CREATE TABLE IF NOT EXISTS episodes (
        run_id TEXT NOT NULL REFERENCES runs(run_id) ON DELETE CASCADE,
        seed INTEGER NOT NULL,
        episode INTEGER NOT NULL,
        "return" REAL,
        length INTEGER NOT NULL,
        truncated INTEGER NOT NULL,
        epsilon REAL,
        beta REAL,
        alpha REAL,
        gamma REAL,
        entropy REAL,
        world_rev INTEGER NOT NULL,
        PRIMARY KEY (run_id, seed, episode)) WITHOUT ROWID""",
    """CREATE TABLE IF NOT EXISTS events (
        run_id TEXT NOT NULL REFERENCES runs(run_id) ON DELETE CASCADE,
        episode INTEGER NOT NULL,
        param TEXT NOT NULL,
        value)""",
    "CREATE INDEX IF NOT EXISTS events_by_run ON events(run_id, episode)",
    """CREATE TABLE IF NOT EXISTS state (
        run_id TEXT PRIMARY KEY NOT NULL REFERENCES runs(run_id) ON DELETE CASCADE,
        episodes_done INTEGER NOT NULL,
        q BLOB NOT NULL, q_dtype TEXT NOT NULL, q_shape TEXT NOT NULL,
        rng BLOB NOT NULL, rng_dtype TEXT NOT NULL, rng_shape TEXT NOT NULL,
        visits BLOB NOT NULL, visits_dtype TEXT NOT NULL, visits_shape TEXT NOT NULL)""",
    """CREATE TABLE IF NOT EXISTS q_history (
        run_id TEXT NOT NULL REFERENCES runs(run_id) ON DELETE CASCADE,
        episode INTEGER NOT NULL,
        q BLOB NOT NULL, q_dtype TEXT NOT NULL, q_shape TEXT NOT NULL,
        PRIMARY KEY (run_id, episode)) WITHOUT ROWID""",
)

_SELECT_ROWS = (
    'SELECT seed, episode, "return", length, truncated, epsilon, beta, alpha, gamma, entropy, '
    "world_rev FROM episodes WHERE run_id = ? ORDER BY seed, episode"
)
_INSERT_ROW = "INSERT INTO episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
_BIN_COLUMNS = ("seed", "bin", "return", "length", "truncated", "entropy", "epsilon", "alpha", "beta", "world_rev")
_SELECT_BINS = (
    'SELECT seed, episode / ?1 AS bin, AVG("return"), AVG(length), AVG(truncated), AVG(entropy), '
    "AVG(epsilon), AVG(alpha), AVG(beta), AVG(world_rev) FROM episodes WHERE run_id = ?2 "
    "GROUP BY seed, bin ORDER BY seed, bin"
)

T = TypeVar("T")


class StoreError(UserError, RuntimeError):
    """The store file cannot be used (read-only, removed, full, not a database, ...); one line."""


class DuplicateRow(UserError, ValueError):
    """A write would store a (seed, episode) of a run twice; nothing of that write was saved."""

    def __init__(self, run_id: str, index: int, seed: int, episode: int) -> None:
        super().__init__(
            f"run {run_id!r} would have seed {seed} episode {episode} twice (each (seed, "
            "episode) row must be unique); nothing of this write was saved"
        )
        self.index, self.seed, self.episode = index, seed, episode
        """Position of the offending row among the rows written, and its key."""


@dataclass(frozen=True)
class RunRecord:
    """One run as listed by the store."""

    run_id: str
    label: str
    config: dict[str, Any]
    """The JSON config given at creation: at least env, algo, seeds, seed, episodes."""
    status: str
    """One of :data:`STATUSES`."""
    error: str | None
    """Why the run failed, for status ``error``."""
    episodes_done: int
    """Episodes finished by every seed."""
    created: datetime
    updated: datetime
    owner: str | None = None
    """``host:pid:start-token`` of the process training it; None for imported runs."""

    @property
    def env(self) -> str:
        return self.config["env"]

    @property
    def algo(self) -> str:
        return self.config["algo"]


@dataclass(frozen=True)
class RunState:
    """What continuing a run needs: the latest tables and generators of every seed."""

    q: np.ndarray
    """float64[n_seeds, S, A]."""
    rng: np.ndarray
    """uint64[n_seeds, 4]."""
    visits: np.ndarray
    """int64[n_seeds, S]."""
    episodes_done: int


class _Conn:
    """One thread's connection, closed when its thread ends (a dropped, unclosed connection
    leaks file descriptors); weak-referenceable, unlike ``sqlite3.Connection``."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self.conn = conn
        self.pid = os.getpid()

    def __del__(self) -> None:
        if os.getpid() == self.pid:  # a forked child must never close its parent's connection
            with contextlib.suppress(Exception):
                self.conn.close()


_OPEN_STORES: weakref.WeakSet[RunStore] = weakref.WeakSet()


class RunStore:
    """A SQLite file of runs, safe to share between threads and processes on one host."""

    def __init__(self, path: str | os.PathLike, *, timeout: float = 60.0) -> None:
        """Open (creating directory, file and schema as needed); ``timeout`` bounds lock waits."""
        self.path = pathlib.Path(path).expanduser().absolute()
        self._timeout = float(timeout)
        self._local = threading.local()
        self._conns: weakref.WeakSet[_Conn] = weakref.WeakSet()
        self._conns_lock = threading.Lock()
        self._pid = os.getpid()
        self._inherited: list[tuple[threading.local, weakref.WeakSet[_Conn]]] = []
        self._closed = False
        self._identity: tuple[int, int] | None = None
        self.read_only = False
        """The file cannot be written: reads work, writes raise StoreError."""
        self._make_parent()
        with self._creation_lock():
            if not self.path.exists():
                self._prepare_fresh_file()
            try:
                self._run(self._create_schema, write=True, wal=True)
            except StoreError:
                if not self.path.is_file() or os.access(self.path, os.W_OK):
                    raise
                self.read_only = True
                self._run(self._check_schema)
        self._identity = self._file_identity()
        _OPEN_STORES.add(self)

    @staticmethod
    def default_path() -> pathlib.Path:
        """``$RLINF_DB`` if set, else the per-user data directory, so every tool finds one store."""
        env = os.environ.get("RLINF_DB")
        if env:
            return pathlib.Path(env).expanduser()
        return pathlib.Path(platformdirs.user_data_dir("rlinf", appauthor=False)) / "runs.sqlite"

    # ----------------------------------------------------------------- writing
    def create_run(self, run_id: str, config: dict, *, label: str = "", owner: str | None = None) -> None:
        """Record a new run as ``running``, owned by this process unless ``owner`` is given."""
        config_json = _config_json(config)
        owner = owner if owner is not None else process_owner()

        def txn(conn: sqlite3.Connection) -> None:
            self._insert_run(conn, run_id, config_json, label, "running", owner)

        self._run(txn, write=True)

    def append_chunk(
        self,
        run_id: str,
        rows: dict[str, np.ndarray],
        *,
        q: np.ndarray,
        rng: np.ndarray,
        visits: np.ndarray,
        episodes_done: int,
        events: Sequence[Event] = (),
    ) -> None:
        """Write a chunk's rows, events, latest state and Q snapshot in one transaction: all or nothing."""
        columns = _row_columns(rows)
        event_rows = [(run_id, *e.row()) for e in events]
        arrays = {"q": np.asarray(q), "rng": np.asarray(rng), "visits": np.asarray(visits)}
        leading = {a.shape[0] if a.ndim else None for a in arrays.values()}
        if len(leading) != 1 or None in leading:
            shapes = {name: a.shape for name, a in arrays.items()}
            raise ValueError(f"q, rng and visits must share the leading n_seeds axis, got {shapes}")
        state = [run_id, int(episodes_done)]
        for name, array in arrays.items():
            state.extend(_pack(name, array))
        snapshot = (run_id, int(episodes_done), *_pack("q", arrays["q"].mean(axis=0, dtype=np.float64)))

        def txn(conn: sqlite3.Connection) -> None:
            cur = conn.execute(
                "UPDATE runs SET episodes_done = ?, updated = ? WHERE run_id = ?",
                (int(episodes_done), time.time(), run_id),
            )
            if cur.rowcount == 0:
                raise NotFound(f"no run {run_id!r} in {self.path}; create_run it first")
            self._insert_rows(conn, run_id, columns)
            conn.executemany("INSERT INTO events VALUES (?, ?, ?, ?)", event_rows)
            conn.execute("INSERT OR REPLACE INTO state VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", state)
            _keep_snapshot(conn, snapshot)

        self._run(txn, write=True)

    def import_runs(self, feed: Callable[[Importer], T]) -> T:
        """Run ``feed(importer)`` in one write transaction: the runs it creates are committed
        together, or (on any error, or a killed process) not at all. Holds the write lock while
        it runs, so other writers wait (up to the store's timeout)."""
        calls = []

        def txn(conn: sqlite3.Connection) -> T:
            if calls:  # a retry would replay a stream that was already read
                raise StoreError(f"run store {self.path} was locked in the middle of an import; nothing was imported")
            calls.append(1)
            return feed(Importer(self, conn))

        return self._run(txn, write=True)

    def set_status(self, run_id: str, status: str, error: str | None = None) -> None:
        """Change a run's status; ``running`` also makes this process its owner (continuing it)."""
        if status not in STATUSES:
            expected = ", ".join(STATUSES)
            raise ValueError(f"unknown run status {status!r}; expected one of {expected}")

        def txn(conn: sqlite3.Connection) -> None:
            if status == "running":
                sql = "UPDATE runs SET status = ?, error = ?, updated = ?, owner = ? "
                args: tuple = (status, error, time.time(), process_owner(), run_id)
            else:
                sql = "UPDATE runs SET status = ?, error = ?, updated = ? "
                args = (status, error, time.time(), run_id)
            self._require(conn.execute(sql + "WHERE run_id = ?", args).rowcount, run_id)

        self._run(txn, write=True)

    def claim(self, run_id: str, statuses: Sequence[str]) -> bool:
        """Make a run ``running`` and owned by this process if, and only if, its status is one of
        ``statuses`` now: one conditional UPDATE, so of two processes continuing one run exactly
        one gets True (the other must not train it)."""
        marks = ", ".join("?" * len(statuses))
        sql = (
            "UPDATE runs SET status = 'running', error = NULL, updated = ?, owner = ? "
            f"WHERE run_id = ? AND status IN ({marks})"
        )

        def txn(conn: sqlite3.Connection) -> bool:
            return conn.execute(sql, (time.time(), process_owner(), run_id, *statuses)).rowcount == 1

        return self._run(txn, write=True)

    def mark_interrupted(self) -> list[str]:
        """Mark ``running`` (or ``paused``) runs whose owner process is gone as ``interrupted``;
        return them (none in a read-only store, which cannot be changed)."""
        if self.read_only:
            return []

        def txn(conn: sqlite3.Connection) -> list[str]:
            rows = conn.execute("SELECT run_id, owner FROM runs WHERE status IN ('running', 'paused')")
            gone = [run_id for run_id, owner in rows.fetchall() if not owner_alive(owner)]
            now = time.time()
            conn.executemany(
                "UPDATE runs SET status = 'interrupted', updated = ? WHERE run_id = ?",
                [(now, run_id) for run_id in gone],
            )
            return gone

        return self._run(txn, write=True)

    def rename(self, run_id: str, label: str) -> None:
        """Set the label shown in the dashboard."""

        def txn(conn: sqlite3.Connection) -> None:
            sql = "UPDATE runs SET label = ?, updated = ? WHERE run_id = ?"
            self._require(conn.execute(sql, (str(label), time.time(), run_id)).rowcount, run_id)

        self._run(txn, write=True)

    def delete(self, run_ids: Sequence[str]) -> int:
        """Delete runs with all their rows, events and state; unknown ids are skipped."""

        def txn(conn: sqlite3.Connection) -> int:
            return sum(
                conn.execute("DELETE FROM runs WHERE run_id = ?", (run_id,)).rowcount
                for run_id in dict.fromkeys(run_ids)
            )

        return self._run(txn, write=True)

    # ----------------------------------------------------------------- reading
    def list_runs(self) -> list[RunRecord]:
        """All runs, oldest first."""

        def txn(conn: sqlite3.Connection) -> list[RunRecord]:
            rows = conn.execute("SELECT * FROM runs ORDER BY created, run_id").fetchall()
            return [_record(row) for row in rows]

        return self._run(txn)

    def get_run(self, run_id: str) -> RunRecord:
        """One run; KeyError if the store has no such run."""

        def txn(conn: sqlite3.Connection) -> RunRecord:
            row = conn.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone()
            self._require(row is not None, run_id)
            return _record(row)

        return self._run(txn)

    def episodes(self, run_ids: Sequence[str]) -> dict[str, np.ndarray]:
        """All rows of these runs as columns, ordered by the given run order, seed, episode."""
        run_ids = list(dict.fromkeys(run_ids))

        def txn(conn: sqlite3.Connection) -> list[tuple[str, dict, list[tuple]]]:
            out = []
            for run_id in run_ids:
                row = conn.execute("SELECT config_json FROM runs WHERE run_id = ?", (run_id,)).fetchone()
                self._require(row is not None, run_id)
                cursor = conn.cursor()
                cursor.row_factory = None  # plain tuples: several times faster than sqlite3.Row
                rows = cursor.execute(_SELECT_ROWS, (run_id,)).fetchall()
                out.append((run_id, json.loads(row[0]), rows))
            return out

        return _columns(self._run(txn))

    def iter_episodes(self, run_ids: Sequence[str], *, batch_rows: int = BATCH_ROWS) -> Iterator[dict[str, np.ndarray]]:
        """The runs' rows as :meth:`episodes` gives them, in batches of at most ``batch_rows`` rows
        (each from one run), read from one snapshot on a connection of its own."""
        run_ids = list(dict.fromkeys(run_ids))
        conn = self._open()
        try:
            conn.execute("BEGIN")
            configs = []
            for run_id in run_ids:
                row = conn.execute("SELECT config_json FROM runs WHERE run_id = ?", (run_id,)).fetchone()
                self._require(row is not None, run_id)
                configs.append((run_id, json.loads(row[0])))
            for run_id, config in configs:
                cursor = conn.cursor()
                cursor.row_factory = None
                cursor.execute(_SELECT_ROWS, (run_id,))
                while rows := cursor.fetchmany(batch_rows):
                    yield _columns([(run_id, config, rows)])
            conn.execute("COMMIT")
        except sqlite3.Error as exc:
            raise self._error(exc) from exc
        finally:
            conn.close()

    def episode_bins(self, run_id: str, width: int) -> dict[str, np.ndarray]:
        """The run's rows averaged over bins of ``width`` episodes per seed, computed inside
        SQLite so only seeds x bins rows reach Python: columns ``seed``, ``bin`` and the means of
        return, length, truncated, entropy, epsilon, alpha, beta and world_rev."""
        if width < 1:
            raise ValueError(f"bin width must be >= 1, got {width}")

        def txn(conn: sqlite3.Connection) -> list[tuple]:
            self._require(_exists(conn, run_id), run_id)
            cursor = conn.cursor()
            cursor.row_factory = None
            return cursor.execute(_SELECT_BINS, (width, run_id)).fetchall()

        rows = self._run(txn)
        fields = list(zip(*rows)) or [()] * len(_BIN_COLUMNS)
        # seed and bin are exact integers (a seed may exceed 2**53); the rest are means
        return {
            name: np.array(values, dtype=np.int64 if name in ("seed", "bin") else np.float64)
            for name, values in zip(_BIN_COLUMNS, fields, strict=True)
        }

    def events(self, run_id: str) -> list[Event]:
        """The run's parameter changes and grid edits in episode order."""

        def txn(conn: sqlite3.Connection) -> list[Event]:
            self._require(_exists(conn, run_id), run_id)
            rows = conn.execute(
                "SELECT episode, param, value FROM events WHERE run_id = ? ORDER BY episode, rowid",
                (run_id,),
            ).fetchall()
            return [Event.from_row(row) for row in rows]

        return self._run(txn)

    def load_state(self, run_id: str) -> RunState | None:
        """The latest stored state, to continue the run; None if no chunk was written yet."""

        def txn(conn: sqlite3.Connection) -> sqlite3.Row | None:
            self._require(_exists(conn, run_id), run_id)
            return conn.execute("SELECT * FROM state WHERE run_id = ?", (run_id,)).fetchone()

        row = self._run(txn)
        if row is None:
            return None
        arrays = {name: self._unpack(run_id, name, row) for name in _STATE_ARRAYS}
        return RunState(episodes_done=int(row["episodes_done"]), **arrays)

    def q_history(self, run_id: str) -> tuple[np.ndarray, np.ndarray]:
        """(int64[K] episodes, increasing; float64[K, S, A] mean Q over seeds after each) of the
        snapshots kept (K = 0 for a run saved before the history existed, or imported)."""

        def txn(conn: sqlite3.Connection) -> list[sqlite3.Row]:
            self._require(_exists(conn, run_id), run_id)
            if conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'q_history'").fetchone() is None:
                return []  # a read-only store from before the table
            sql = "SELECT * FROM q_history WHERE run_id = ? ORDER BY episode"
            return conn.execute(sql, (run_id,)).fetchall()

        rows = self._run(txn)
        qs = [self._unpack(run_id, "q", row) for row in rows]
        last = qs[-1].shape if qs else (0, 0)
        keep = [i for i, q in enumerate(qs) if q.shape == last]  # a Q of another shape is of another world
        episodes = np.array([int(rows[i]["episode"]) for i in keep], dtype=np.int64)
        return episodes, np.array([qs[i] for i in keep], dtype=np.float64).reshape(len(keep), *last)

    def close(self) -> None:
        """Close every thread's connection; call when no other thread is using the store."""
        self._closed = True
        _OPEN_STORES.discard(self)
        with self._conns_lock:
            holders, self._conns = list(self._conns), weakref.WeakSet()
        for holder in holders:
            with contextlib.suppress(sqlite3.Error):
                holder.conn.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RunStore({str(self.path)!r})"

    def transaction(self, fn: Callable[[sqlite3.Connection], T], *, write: bool = False) -> T:
        """Run ``fn`` in one transaction on this store's file, with its retries and errors: for
        tables kept beside the runs by other modules (rlinf.store.demos)."""
        return self._run(fn, write=write)

    # ----------------------------------------------------------------- helpers
    def _run(self, fn: Callable[[sqlite3.Connection], T], *, write: bool = False, wal: bool = False) -> T:
        """Run ``fn`` in one transaction, retrying while another writer holds the lock."""
        deadline = time.monotonic() + self._timeout
        delay = 0.02
        while True:
            if write:
                if self.read_only:
                    raise StoreError(
                        f"run store {self.path} is read-only; make it and its directory "
                        "writable, or set RLINF_DB to a writable path"
                    )
                self._check_file()
            conn = self._connection()
            try:
                if wal:
                    conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("BEGIN IMMEDIATE" if write else "BEGIN")
                try:
                    result = fn(conn)
                    conn.execute("COMMIT")
                except BaseException:
                    if conn.in_transaction:
                        with contextlib.suppress(sqlite3.Error):
                            conn.execute("ROLLBACK")
                    raise
                return result
            except sqlite3.IntegrityError as exc:
                raise ValueError(f"run store {self.path}: {exc}") from exc
            except sqlite3.OperationalError as exc:
                if _code(exc) in (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED) and (time.monotonic() < deadline):
                    time.sleep(delay)
                    delay = min(2 * delay, 0.5)
                    continue
                raise self._error(exc) from exc
            except sqlite3.ProgrammingError as exc:
                if self._closed:
                    raise StoreError(f"run store {self.path} is closed") from exc
                raise
            except sqlite3.Error as exc:
                raise self._error(exc) from exc

    def _connection(self) -> sqlite3.Connection:
        """This thread's connection, opened on first use."""
        if self._closed:
            raise StoreError(f"run store {self.path} is closed")
        if os.getpid() != self._pid:  # forked: keep the parent's connections, never close them
            self._inherited.append((self._local, self._conns))
            self._pid, self._local, self._conns = os.getpid(), threading.local(), weakref.WeakSet()
        holder = getattr(self._local, "holder", None)
        if holder is None:
            holder = self._local.holder = _Conn(self._open())
            with self._conns_lock:
                self._conns.add(holder)
        return holder.conn

    def _open(self) -> sqlite3.Connection:
        """A new connection (read-only for a read-only store)."""
        target = f"file:{quote(str(self.path))}?mode=ro" if self.read_only else self.path
        try:
            conn = sqlite3.connect(
                target,
                timeout=min(_BUSY_TIMEOUT_S, self._timeout),
                isolation_level=None,
                check_same_thread=False,
                uri=self.read_only,
            )
            conn.row_factory = sqlite3.Row
            conn.execute("PRAGMA foreign_keys = ON")
            conn.execute("PRAGMA synchronous = NORMAL")
        except sqlite3.Error as exc:
            raise self._error(exc) from exc
        return conn

    def _check_schema(self, conn: sqlite3.Connection) -> int:
        """The file's schema version; StoreError if this rlinf cannot read it."""
        version = conn.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"run store {self.path} has schema {version}, newer than this rlinf's "
                f"{SCHEMA_VERSION}; upgrade rlinf or set RLINF_DB to another file"
            )
        if self.read_only and version < SCHEMA_VERSION:
            raise StoreError(
                f"run store {self.path} is read-only and not a run store yet; set RLINF_DB to a writable path"
            )
        return version

    def _create_schema(self, conn: sqlite3.Connection) -> None:
        self._check_schema(conn)
        for sql in _SCHEMA:
            conn.execute(sql)
        conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def _insert_run(
        self,
        conn: sqlite3.Connection,
        run_id: str,
        config_json: str,
        label: str,
        status: str,
        owner: str | None,
        episodes_done: int = 0,
    ) -> None:
        check_run_id(run_id)
        if _exists(conn, run_id):
            raise IdError(f"run {run_id!r} already exists in {self.path}; choose another id")
        now = time.time()
        conn.execute(
            "INSERT INTO runs VALUES (?, ?, ?, ?, NULL, ?, ?, ?, ?)",
            (run_id, str(label), config_json, status, episodes_done, owner, now, now),
        )

    def _insert_rows(self, conn: sqlite3.Connection, run_id: str, columns: dict[str, np.ndarray]) -> None:
        """Insert rows in batches (bounded memory); a duplicate (seed, episode) inserts none of
        them and raises DuplicateRow naming the first one."""
        conn.execute("SAVEPOINT chunk_rows")
        try:
            n = len(columns["seed"])
            for start in range(0, n, BATCH_ROWS):
                values = [columns[name][start : start + BATCH_ROWS].tolist() for name in ROW_COLUMNS]
                conn.executemany(_INSERT_ROW, zip(repeat(run_id), *values))
        except sqlite3.IntegrityError as exc:
            conn.execute("ROLLBACK TO chunk_rows")
            conn.execute("RELEASE chunk_rows")
            raise _first_duplicate(conn, run_id, columns) from exc
        conn.execute("RELEASE chunk_rows")

    def _unpack(self, run_id: str, name: str, row: sqlite3.Row) -> np.ndarray:
        try:
            dtype = np.dtype(row[f"{name}_dtype"])
            shape = tuple(int(n) for n in json.loads(row[f"{name}_shape"]))
            if dtype.kind not in "biuf" or dtype.itemsize * int(np.prod(shape)) != len(row[name]):
                raise ValueError("size or dtype mismatch")
            return np.frombuffer(row[name], dtype=dtype).reshape(shape).copy()
        except (TypeError, ValueError) as exc:
            raise StoreError(
                f"run store {self.path}: stored {name} of run {run_id!r} is damaged ({exc}); start the run afresh"
            ) from exc

    def _require(self, found: object, run_id: str) -> None:
        if not found:
            raise NotFound(f"no run {run_id!r} in {self.path}")

    def _make_parent(self) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(
                f"cannot create the run store directory {self.path.parent} "
                f"({exc.strerror or exc}); set RLINF_DB to a writable path"
            ) from exc

    @contextlib.contextmanager
    def _creation_lock(self) -> Iterator[None]:
        """Serialise opening among rlinf processes, so a fresh file's sidecars are not raced."""
        fd = None
        if fcntl is not None:
            with contextlib.suppress(OSError):
                fd = os.open(self.path.parent, os.O_RDONLY)
                fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fd is not None:
                os.close(fd)

    def _prepare_fresh_file(self) -> None:
        """Before creating the file: refuse while a removed predecessor is still open, else drop
        its leftover ``-wal``/``-shm`` (SQLite would otherwise replay them into the new file)."""
        sidecars = [pathlib.Path(f"{self.path}{suffix}") for suffix in ("-wal", "-shm")]
        held_here = any(s.path == self.path and not s._closed for s in list(_OPEN_STORES))
        if held_here or _shm_in_use(sidecars[1]):
            raise StoreError(
                f"run store {self.path} was deleted but a process still has it open; stop that "
                f"process (or close its RunStore) and retry, or set RLINF_DB to another path"
            )
        for p in sidecars:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()

    def _file_identity(self) -> tuple[int, int] | None:
        try:
            st = os.stat(self.path)
        except OSError:
            return None
        return st.st_dev, st.st_ino

    def _check_file(self) -> None:
        """Refuse to write into a file that was deleted or replaced since it was opened."""
        if self._identity is not None and self._file_identity() != self._identity:
            raise StoreError(
                f"run store {self.path} was removed or replaced while in use; new results "
                "cannot be saved there - restart rlinf to start a fresh store"
            )

    def _error(self, exc: sqlite3.Error) -> StoreError:
        """One actionable line for an SQLite failure a user can meet."""
        code, where = _code(exc), f"run store {self.path}"
        hint = "set RLINF_DB to a writable path"
        if code == sqlite3.SQLITE_READONLY:
            return StoreError(f"{where} is read-only ({exc}); make it and its directory writable, or {hint}")
        if code in (sqlite3.SQLITE_CANTOPEN, sqlite3.SQLITE_PERM, sqlite3.SQLITE_AUTH):
            return StoreError(f"cannot open {where} ({exc}); check that it and its directory are writable, or {hint}")
        if code == sqlite3.SQLITE_FULL:
            return StoreError(f"{where}: the disk is full; earlier chunks are safe - free space or {hint}")
        if code == sqlite3.SQLITE_IOERR:
            return StoreError(
                f"{where}: the disk refused a write or read ({exc}); earlier chunks are safe - check the disk or {hint}"
            )
        if code in (sqlite3.SQLITE_NOTADB, sqlite3.SQLITE_CORRUPT):
            return StoreError(f"{where} is not a usable run store ({exc}); move it away or {hint}")
        if code in (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED):
            return StoreError(
                f"{where} stayed locked by another program for over {self._timeout:g} s; "
                "close it (e.g. an open sqlite3 shell) and retry"
            )
        return StoreError(f"{where}: {exc}")


class Importer:
    """What an import does inside :meth:`RunStore.import_runs`' one transaction."""

    def __init__(self, store: RunStore, conn: sqlite3.Connection) -> None:
        self._store, self._conn = store, conn

    def exists(self, run_id: str) -> bool:
        return _exists(self._conn, run_id)

    def create(self, run_id: str, config: dict, *, label: str = "") -> None:
        """Record an ``imported`` run (its final config and size come with :meth:`finish`)."""
        self._store._insert_run(self._conn, run_id, _config_json(config), label, "imported", None)

    def add_rows(self, run_id: str, rows: dict[str, np.ndarray]) -> None:
        """Insert rows of a created run; DuplicateRow if a (seed, episode) repeats."""
        self._store._insert_rows(self._conn, run_id, _row_columns(rows))

    def seed_spans(self, run_id: str) -> list[tuple[int, int, int, int]]:
        """(seed, rows, first episode, last episode) of each seed of the run, by seed."""
        sql = (
            "SELECT seed, COUNT(*), MIN(episode), MAX(episode) FROM episodes "
            "WHERE run_id = ? GROUP BY seed ORDER BY seed"
        )
        return [tuple(r) for r in self._conn.execute(sql, (run_id,)).fetchall()]

    def row(self, run_id: str, seed: int, episode: int) -> dict[str, float]:
        """One stored row's columns."""
        found = self._conn.execute(
            _SELECT_ROWS.replace("ORDER BY", "AND seed = ? AND episode = ? ORDER BY"), (run_id, seed, episode)
        ).fetchone()
        return dict(zip(ROW_COLUMNS, found))

    def seed_columns(self, run_id: str, seed: int, names: Sequence[str]) -> dict[str, np.ndarray]:
        """Float columns (``names`` of ROW_COLUMNS) of one seed's rows in episode order (NULL is NaN)."""
        unknown = [n for n in names if n not in ROW_COLUMNS or n in INTEGER_COLUMNS]
        if unknown:
            raise ValueError(f"not float episode columns: {unknown}")
        sql = "SELECT {} FROM episodes WHERE run_id = ? AND seed = ? ORDER BY episode".format(
            ", ".join(f'"{n}"' for n in names)
        )
        rows = self._conn.execute(sql, (run_id, seed)).fetchall()
        table = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
        return {name: table[:, i].copy() for i, name in enumerate(names)}

    def finish(self, run_id: str, config: dict, episodes_done: int, events: Sequence[Event] = ()) -> None:
        """Set an imported run's final config, size and parameter-change events."""
        self._conn.execute(
            "UPDATE runs SET config_json = ?, episodes_done = ? WHERE run_id = ?",
            (_config_json(config), int(episodes_done), run_id),
        )
        self._conn.executemany("INSERT INTO events VALUES (?, ?, ?, ?)", [(run_id, *e.row()) for e in events])


def _shm_in_use(shm: pathlib.Path) -> bool:
    """Whether another process holds SQLite's shared lock on a ``-shm`` file (True when unsure)."""
    try:
        fd = os.open(shm, os.O_RDWR)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        if fcntl is None:
            return True
        fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB, 1, _SHM_DMS_BYTE)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


# ---------------------------------------------------------------- conversions
def _code(exc: sqlite3.Error) -> int:
    return getattr(exc, "sqlite_errorcode", 0) & 0xFF


def _exists(conn: sqlite3.Connection, run_id: str) -> bool:
    return conn.execute("SELECT 1 FROM runs WHERE run_id = ?", (run_id,)).fetchone() is not None


def _config_json(config: dict) -> str:
    if not isinstance(config, dict):
        raise ValueError(f"run config must be a dict, got {type(config).__name__}")
    missing = [key for key in REQUIRED_CONFIG if key not in config]
    if missing:
        raise ValueError(f"run config lacks {', '.join(missing)}")
    try:
        return json.dumps(config, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"run config must be JSON-serializable: {exc}") from exc


def _row_columns(rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Validate a chunk's columns as equal-length int64/float64 arrays.

    ``beta`` may be absent or None for algorithms without one (stored NULL, read back as NaN);
    a chunk without episodes (a state-only save) may omit any column; ``run_id``, ``env`` and
    ``algo`` columns, if present, are ignored: they come from the run.
    """
    unknown = sorted(set(rows) - set(ROW_COLUMNS) - _RUN_COLUMNS)
    given = {k: np.asarray(v) for k, v in rows.items() if k in ROW_COLUMNS and v is not None}
    for name, column in given.items():
        if column.ndim != 1:
            raise ValueError(f"episode rows: column {name!r} must be 1-D, got shape {column.shape}")
    sizes = {name: column.size for name, column in given.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"episode rows: columns differ in length: {sizes}")
    n = next(iter(sizes.values()), 0)
    missing = [name for name in ROW_COLUMNS if name not in given and name != "beta"] if n else []
    if unknown or missing:
        raise ValueError(f"episode rows: missing {missing or 'nothing'}, unknown {unknown or 'nothing'}")
    out: dict[str, np.ndarray] = {}
    for name in ROW_COLUMNS:
        column = given.get(name, np.full(n, np.nan))
        if name in INTEGER_COLUMNS:
            if column.size and column.dtype.kind not in "biu":
                raise ValueError(f"episode rows: column {name!r} must hold integers, got {column.dtype}")
            out[name] = column.astype(np.int64)
        else:
            out[name] = column.astype(np.float64)
    return out


def _pack(name: str, array: np.ndarray) -> tuple[bytes, str, str]:
    """Raw bytes, dtype string and JSON shape: round-trips bit-exactly without pickle."""
    array = np.ascontiguousarray(array)
    if array.dtype.kind not in "biuf":
        raise ValueError(f"state array {name!r} must be numeric, got {array.dtype}")
    return array.tobytes(), array.dtype.str, json.dumps(list(array.shape))


def _keep_snapshot(conn: sqlite3.Connection, snapshot: tuple) -> None:
    """Store one Q snapshot, drop any after its episode (the state went back), then thin the run's
    snapshots to :data:`MAX_Q_SNAPSHOTS` by dropping the interior one whose neighbours are closest
    on a log(1 + episode) axis."""
    run_id, episode = snapshot[:2]
    conn.execute("DELETE FROM q_history WHERE run_id = ? AND episode > ?", (run_id, episode))
    conn.execute("INSERT OR REPLACE INTO q_history VALUES (?, ?, ?, ?, ?)", snapshot)
    sql = "SELECT episode FROM q_history WHERE run_id = ? ORDER BY episode"
    episodes = [row[0] for row in conn.execute(sql, (run_id,)).fetchall()]
    while len(episodes) > MAX_Q_SNAPSHOTS:
        at = np.log1p(np.asarray(episodes, dtype=np.float64))
        drop = 1 + int(np.argmin(at[2:] - at[:-2]))
        conn.execute("DELETE FROM q_history WHERE run_id = ? AND episode = ?", (run_id, episodes.pop(drop)))


def _record(row: sqlite3.Row) -> RunRecord:
    def stamp(t: float) -> datetime:
        return datetime.fromtimestamp(t, UTC)

    return RunRecord(
        run_id=row["run_id"],
        label=row["label"],
        config=json.loads(row["config_json"]),
        status=row["status"],
        error=row["error"],
        episodes_done=int(row["episodes_done"]),
        created=stamp(row["created"]),
        updated=stamp(row["updated"]),
        owner=row["owner"],
    )


def _columns(runs: list[tuple[str, dict, list[tuple]]]) -> dict[str, np.ndarray]:
    """Stack fetched rows into contract-ordered numpy columns (NULL floats become NaN)."""
    n = sum(len(rows) for _, _, rows in runs)
    out: dict[str, np.ndarray] = {}
    for name, key in (("run_id", None), ("env", "env"), ("algo", "algo")):
        column = np.empty(n, dtype=object)
        start = 0
        for run_id, config, rows in runs:
            column[start : start + len(rows)] = run_id if key is None else config[key]
            start += len(rows)
        out[name] = column
    flat = [row for _, _, rows in runs for row in rows]
    table = np.array(flat, dtype=np.float64).reshape(n, len(ROW_COLUMNS))  # NULL becomes NaN
    for i, name in enumerate(ROW_COLUMNS):
        if name in INTEGER_COLUMNS:  # from the tuples: float64 is exact only to 2**53, a seed goes to 2**62
            out[name] = np.fromiter(map(operator.itemgetter(i), flat), dtype=np.int64, count=n)
        else:
            out[name] = table[:, i].copy()
    return out


def _first_duplicate(conn: sqlite3.Connection, run_id: str, columns: dict[str, np.ndarray]) -> DuplicateRow:
    """The first row that collides, within the rows or with stored rows."""
    pairs = np.stack([columns["seed"], columns["episode"]], axis=1)
    _, first = np.unique(pairs, axis=0, return_index=True)
    repeated = np.setdiff1d(np.arange(len(pairs)), first)
    if repeated.size:
        index = int(repeated.min())
        return DuplicateRow(run_id, index, *map(int, pairs[index]))
    for index, (seed, episode) in enumerate(pairs.tolist()):
        if conn.execute(
            "SELECT 1 FROM episodes WHERE run_id = ? AND seed = ? AND episode = ?",
            (run_id, seed, episode),
        ).fetchone():
            return DuplicateRow(run_id, index, seed, episode)
    return DuplicateRow(run_id, -1, -1, -1)
