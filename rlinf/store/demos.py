"""Demonstrations kept in the run store's SQLite file (tables ``demos`` and ``demo_steps``,
created beside the runs on first use), their CSV, and rollouts of a stored agent as one.

Each stored set is owned by the browser that recorded or uploaded it (``owner``; NULL for sets
imported with the CLI): a page lists, extends and deletes only its owner's sets. Every write
is bounded: :data:`MAX_DEMOS_PER_OWNER` sets per owner, :data:`MAX_DEMOS` sets and
:data:`MAX_DEMO_STEPS` steps in the whole store, and per set the limits of rlinf.core.demos.
"""

from __future__ import annotations

import csv
import math
import os
import secrets
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from rlinf.core import settings
from rlinf.core.demos import DEMO_COLUMNS, MAX_EPISODES, MAX_SET_STEPS, DemoError, Demos, check, sample
from rlinf.core.errors import NotFound, UserError
from rlinf.core.ids import check_run_id, is_run_id, shown
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.policy import policy_without_exploration
from rlinf.store.export import TableFileError, to_csv_text, write_csv
from rlinf.store.runstore import RunStore, StoreError

MAX_DEMOS_PER_OWNER = settings.whole("RLINF_MAX_DEMOS_PER_OWNER", 10)
"""Demonstration sets one browser may keep (RLINF_MAX_DEMOS_PER_OWNER)."""
MAX_DEMOS = settings.whole("RLINF_MAX_DEMOS", 200)
"""Demonstration sets the store keeps in all (RLINF_MAX_DEMOS)."""
MAX_DEMO_STEPS = settings.whole("RLINF_MAX_DEMO_STEPS", 2_000_000)
"""Steps the store keeps over all sets (RLINF_MAX_DEMO_STEPS; about 40 bytes each)."""
MAX_DEMOS_PER_ADDRESS = settings.whole("RLINF_MAX_DEMOS_PER_ADDRESS", 2 * MAX_DEMOS_PER_OWNER)
"""Sets one client address may keep, whatever browser identities it shows (RLINF_MAX_DEMOS_PER_ADDRESS):
minted cookies cannot fill the store's ceilings for everyone."""
MAX_DEMO_STEPS_PER_ADDRESS = settings.whole("RLINF_MAX_DEMO_STEPS_PER_ADDRESS", MAX_DEMO_STEPS // 10)
"""Steps the sets of one client address may hold in all (RLINF_MAX_DEMO_STEPS_PER_ADDRESS)."""
MAX_FILE_BYTES = 16 * 2**20
"""Largest demonstrations CSV read (a full set of 100,000 steps is about 4 MiB)."""

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS demos (
        demo_id TEXT PRIMARY KEY NOT NULL,
        env TEXT NOT NULL,
        owner TEXT,
        created REAL NOT NULL,
        updated REAL NOT NULL,
        address TEXT)""",
    "CREATE INDEX IF NOT EXISTS demos_by_owner ON demos(owner)",
    """CREATE TABLE IF NOT EXISTS demo_steps (
        demo_id TEXT NOT NULL REFERENCES demos(demo_id) ON DELETE CASCADE,
        episode INTEGER NOT NULL,
        t INTEGER NOT NULL,
        state INTEGER NOT NULL,
        action INTEGER NOT NULL,
        reward REAL NOT NULL,
        next_state INTEGER NOT NULL,
        PRIMARY KEY (demo_id, episode, t)) WITHOUT ROWID""",
)
_SUMMARY = (
    "SELECT d.demo_id, d.env, d.owner, d.created, COUNT(DISTINCT s.episode), COUNT(s.t) "
    "FROM demos d LEFT JOIN demo_steps s ON s.demo_id = d.demo_id"
)


class DemoLimit(UserError, ValueError):
    """A ceiling of the store or of a set would be passed; nothing was written."""


class NotOwner(UserError, PermissionError):
    """The set belongs to another browser."""


@dataclass(frozen=True)
class DemoRecord:
    demo_id: str
    env: str
    owner: str | None
    created: float
    episodes: int
    steps: int


class DemoStore:
    """Demonstration sets in the file of a :class:`RunStore` (its connections, locks and retries)."""

    def __init__(self, store: RunStore) -> None:
        self.store = store
        if not store.read_only:
            store.transaction(_create_schema, write=True)

    def create(self, env_id: str, owner: str | None, demo_id: str | None = None, *, address: str | None = None) -> str:
        """A new empty set of ``env_id`` owned by ``owner`` (from the client ``address``, the
        keyed form the store keeps); DemoLimit past a ceiling."""
        demo_id = check_run_id(demo_id) if demo_id is not None else f"demo-{secrets.token_hex(4)}"

        def txn(conn: sqlite3.Connection) -> str:
            self._insert(conn, demo_id, env_id, owner, address)
            return demo_id

        return self.store.transaction(txn, write=True)

    def start_set(self, owner: str | None, mdp: TabularMDP, steps: Demos, *, address: str | None = None) -> str:
        """A new set of ``mdp``'s world holding the one episode ``steps``, created only if the
        episode passes every check and ceiling (a refused episode leaves no empty set behind);
        its id. DemoLimit or DemoError (one line) and nothing written."""
        if steps.n_episodes != 1:
            raise DemoError(f"expected the steps of one episode, got {steps.n_episodes}")
        demo_id = f"demo-{secrets.token_hex(4)}"
        table = steps.table()
        table["demo_id"] = np.full(steps.n_steps, demo_id, dtype=object)
        table["episode"] = np.zeros(steps.n_steps, dtype=np.int64)
        episode = check(mdp, Demos.from_table(table))

        def txn(conn: sqlite3.Connection) -> str:
            self._insert(conn, demo_id, mdp.env_id, owner, address)
            self._check_total(conn, episode.n_steps, address)
            self._insert_steps(conn, episode)
            return demo_id

        return self.store.transaction(txn, write=True)

    def append_episode(
        self, demo_id: str, owner: str | None, mdp: TabularMDP, steps: Demos, *, address: str | None = None
    ) -> int:
        """Check one episode's steps against ``mdp`` and add them to the set as its next
        episode; its number. NotOwner, DemoLimit or DemoError (one line) and nothing written."""
        if steps.n_episodes != 1:
            raise DemoError(f"expected the steps of one episode, got {steps.n_episodes}")

        def txn(conn: sqlite3.Connection) -> int:
            record = self._owned(conn, demo_id, owner)
            if record.env != mdp.env_id:
                raise DemoError(f"set {demo_id} is of {record.env}, not {mdp.env_id}")
            if record.episodes >= MAX_EPISODES:
                raise DemoLimit(f"set {demo_id} has {MAX_EPISODES} episodes, the most a set keeps: start a new set")
            if record.steps + steps.n_steps > MAX_SET_STEPS:
                raise DemoLimit(f"set {demo_id} would pass {MAX_SET_STEPS:,} steps: start a new set")
            self._check_total(conn, steps.n_steps, address)
            table = steps.table()
            episode = record.episodes
            table["demo_id"] = np.full(steps.n_steps, demo_id, dtype=object)
            table["episode"] = np.full(steps.n_steps, episode)
            check(mdp, Demos.from_table(table))
            self._insert_steps(conn, Demos.from_table(table))
            return episode

        return self.store.transaction(txn, write=True)

    def import_sets(self, demos: Demos, env_id: str, owner: str | None, *, address: str | None = None) -> list[str]:
        """Each demo_id of ``demos`` (checked already) as a new set, all or none."""
        ids = list(dict.fromkeys(demos.demo_id.tolist()))

        def txn(conn: sqlite3.Connection) -> list[str]:
            self._check_total(conn, demos.n_steps, address)
            for demo_id in ids:
                if conn.execute("SELECT 1 FROM demos WHERE demo_id = ?", (demo_id,)).fetchone():
                    raise DemoError(f"a demonstration set {demo_id} is already stored: rename it in the file")
                self._insert(conn, demo_id, env_id, owner, address)
            self._insert_steps(conn, demos)
            return ids

        return self.store.transaction(txn, write=True)

    def list_sets(self, owner: str | None, *, everyone: bool = False) -> list[DemoRecord]:
        """The sets of ``owner`` (or, ``everyone``, all of them), oldest first."""

        def txn(conn: sqlite3.Connection) -> list[DemoRecord]:
            if not _has_tables(conn):
                return []
            where = "" if everyone else " WHERE d.owner IS ?"
            sql = f"{_SUMMARY}{where} GROUP BY d.demo_id ORDER BY d.created, d.demo_id"
            rows = conn.execute(sql, () if everyone else (owner,))
            return [DemoRecord(*row) for row in rows.fetchall()]

        return self.store.transaction(txn)

    def get(self, demo_id: str) -> tuple[DemoRecord, Demos]:
        """One set and its steps; KeyError if there is none."""

        def txn(conn: sqlite3.Connection) -> tuple[DemoRecord, list[tuple]]:
            record = self._record(conn, demo_id)
            rows = conn.execute(
                "SELECT episode, t, state, action, reward, next_state FROM demo_steps WHERE demo_id = ? "
                "ORDER BY episode, t",
                (demo_id,),
            ).fetchall()
            return record, [tuple(r) for r in rows]

        record, rows = self.store.transaction(txn)
        cols = list(zip(*rows)) or [()] * 6
        table = {name: np.array(values) for name, values in zip(DEMO_COLUMNS[1:], cols)}
        table["demo_id"] = np.full(len(rows), demo_id, dtype=object)
        return record, Demos.from_table(table)

    def delete(self, demo_id: str, owner: str | None) -> None:
        def txn(conn: sqlite3.Connection) -> None:
            self._owned(conn, demo_id, owner)
            conn.execute("DELETE FROM demos WHERE demo_id = ?", (demo_id,))

        self.store.transaction(txn, write=True)

    # ------------------------------------------------------------------ helpers
    def _insert(
        self, conn: sqlite3.Connection, demo_id: str, env_id: str, owner: str | None, address: str | None
    ) -> None:
        if conn.execute("SELECT 1 FROM demos WHERE demo_id = ?", (demo_id,)).fetchone():
            raise DemoError(f"a demonstration set {demo_id} already exists")
        total = conn.execute("SELECT COUNT(*) FROM demos").fetchone()[0]
        if total >= MAX_DEMOS:
            raise DemoLimit(f"the store keeps at most {MAX_DEMOS} demonstration sets and has {total}: delete some")
        if owner is not None:
            mine = conn.execute("SELECT COUNT(*) FROM demos WHERE owner = ?", (owner,)).fetchone()[0]
            if mine >= MAX_DEMOS_PER_OWNER:
                raise DemoLimit(f"you keep {mine} demonstration sets, the most one browser may: delete one first")
        if address is not None:
            here = conn.execute("SELECT COUNT(*) FROM demos WHERE address = ?", (address,)).fetchone()[0]
            if here >= MAX_DEMOS_PER_ADDRESS:
                raise DemoLimit(
                    f"your address keeps {here} demonstration sets, the most one address may, whichever "
                    "browsers made them: delete one first"
                )
        now = time.time()
        conn.execute(
            "INSERT INTO demos (demo_id, env, owner, created, updated, address) VALUES (?, ?, ?, ?, ?, ?)",
            (demo_id, env_id, owner, now, now, address),
        )

    def _insert_steps(self, conn: sqlite3.Connection, demos: Demos) -> None:
        cols = [demos.demo_id.tolist()] + [getattr(demos, c).tolist() for c in DEMO_COLUMNS[1:]]
        conn.executemany("INSERT INTO demo_steps VALUES (?, ?, ?, ?, ?, ?, ?)", zip(*cols))

    def _check_total(self, conn: sqlite3.Connection, adding: int, address: str | None = None) -> None:
        total = conn.execute("SELECT COUNT(*) FROM demo_steps").fetchone()[0]
        if total + adding > MAX_DEMO_STEPS:
            raise DemoLimit(f"the store keeps at most {MAX_DEMO_STEPS:,} demonstration steps and has {total:,}")
        if address is None:
            return
        here = conn.execute(
            "SELECT COUNT(*) FROM demo_steps s JOIN demos d ON d.demo_id = s.demo_id WHERE d.address = ?", (address,)
        ).fetchone()[0]
        if here + adding > MAX_DEMO_STEPS_PER_ADDRESS:
            raise DemoLimit(
                f"your address's sets hold {here:,} steps; one address keeps at most {MAX_DEMO_STEPS_PER_ADDRESS:,}"
            )

    def _record(self, conn: sqlite3.Connection, demo_id: str) -> DemoRecord:
        row = conn.execute(f"{_SUMMARY} WHERE d.demo_id = ? GROUP BY d.demo_id", (demo_id,)).fetchone()
        if row is None:
            raise NotFound(f"no demonstration set {shown(str(demo_id))} in {self.store.path}")
        return DemoRecord(*row)

    def _owned(self, conn: sqlite3.Connection, demo_id: str, owner: str | None) -> DemoRecord:
        record = self._record(conn, demo_id)
        if record.owner is None or record.owner != owner:
            raise NotOwner(f"demonstration set {demo_id} belongs to another browser: it is not yours to change")
        return record


def _create_schema(conn: sqlite3.Connection) -> None:
    """The tables, and the ``address`` column a store made before per-address ceilings lacks."""
    for sql in _SCHEMA:
        conn.execute(sql)
    if "address" not in {row[1] for row in conn.execute("PRAGMA table_info(demos)")}:
        conn.execute("ALTER TABLE demos ADD COLUMN address TEXT")
    conn.execute("CREATE INDEX IF NOT EXISTS demos_by_address ON demos(address)")


def _has_tables(conn: sqlite3.Connection) -> bool:
    return conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'demo_steps'").fetchone() is not None


# ---------------------------------------------------------------------------- CSV


def demos_csv_text(demos: Demos) -> str:
    """The steps as CSV text with the header :data:`DEMO_COLUMNS`."""
    return to_csv_text(DEMO_COLUMNS, demos.table())


def write_demos_csv(path: str | os.PathLike, demos: Demos) -> None:
    write_csv(path, demos_csv_text(demos))


def read_demos_csv(data: bytes | str | os.PathLike | BinaryIO) -> Demos:
    """Parse a demonstrations CSV strictly (the header exactly :data:`DEMO_COLUMNS`, integers
    where integers belong, finite rewards, plain demo ids, at most a set's steps); TableFileError
    naming the problem. The steps still need :func:`rlinf.core.demos.check` against their world."""
    raw = _read_bounded(data)
    if b"\x00" in raw:
        raise TableFileError("not a demonstrations CSV: the file contains binary data")
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError:
        raise TableFileError("not a demonstrations CSV: it is not UTF-8 text") from None
    lines = text.splitlines()
    if not lines:
        raise TableFileError("the file is empty: expected the header " + ",".join(DEMO_COLUMNS))
    try:
        rows = list(csv.reader(lines))
    except csv.Error as exc:
        raise TableFileError(f"not a readable CSV file: {exc}") from None
    if rows[0] != list(DEMO_COLUMNS):
        raise TableFileError(f"not a demonstrations CSV: expected the header {','.join(DEMO_COLUMNS)}")
    body = rows[1:]
    if not body:
        raise TableFileError("the CSV has a header but no steps")
    if len(body) > MAX_SET_STEPS:
        raise TableFileError(f"{len(body):,} steps: a demonstrations file holds at most {MAX_SET_STEPS:,}")
    for i, row in enumerate(body):
        if len(row) != len(DEMO_COLUMNS):
            raise TableFileError(f"row {i + 2} has {len(row)} fields, the header has {len(DEMO_COLUMNS)}")
    cells = list(zip(*body))
    table = {"demo_id": _ids(cells[0])}
    for name, column in zip(DEMO_COLUMNS[1:], cells[1:]):
        table[name] = _numbers(name, column, integer=name != "reward")
    return Demos.from_table(table)


def _read_bounded(data) -> bytes:
    if isinstance(data, (bytes, bytearray, memoryview)):
        raw = bytes(data)
    elif hasattr(data, "read"):
        raw = data.read(MAX_FILE_BYTES + 1)
    else:
        try:
            with Path(data).open("rb") as handle:
                raw = handle.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise TableFileError(f"cannot read {data}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise TableFileError(f"the file is over {MAX_FILE_BYTES // 2**20} MiB, the most a demonstrations file may be")
    return raw


def _ids(column: tuple[str, ...]) -> np.ndarray:
    for i, cell in enumerate(column):
        if not is_run_id(cell):
            raise TableFileError(f"row {i + 2}: demo_id {shown(cell)} is not a plain name (A-Z a-z 0-9 . _ + -)")
    return np.array(column, dtype=object)


def _numbers(name: str, column: tuple[str, ...], integer: bool) -> np.ndarray:
    values = []
    for i, cell in enumerate(column):
        try:
            value = int(cell) if integer else float(cell)
        except ValueError:
            value = None
        if value is None or not (-(2**63) <= value < 2**63 if integer else math.isfinite(value)):
            kind = "a 64-bit integer" if integer else "a finite number"
            raise TableFileError(f"row {i + 2}: {name} {shown(cell)} is not {kind}")
        values.append(value)
    return np.array(values, dtype=np.int64 if integer else np.float64)


# ---------------------------------------------------------------------------- a stored agent


def agent_demos(
    store: RunStore, run_id: str, *, episodes: int, max_steps: int, seed: int = 0
) -> tuple[TabularMDP, Demos]:
    """``episodes`` rollouts of a stored run's policy without exploration (soft: softmax of its
    mean Q over seeds; hard: greedy, ties split) on its world, as a demonstration set named
    after the run."""
    record = store.get_run(run_id)
    if record.config.get("edits"):
        raise DemoError(f"run {run_id} trained on an edited world: its rollouts do not show {record.env}")
    state = store.load_state(run_id)
    if state is None:
        raise StoreError(f"run {run_id} has no stored Q-table yet")
    mdp = compile_env(record.env)
    q = state.q.mean(axis=0)
    if q.shape != (mdp.n_states, mdp.n_actions):
        raise StoreError(f"run {run_id}'s Q-table does not fit {record.env}")
    pi = policy_without_exploration(q, soft=record.algo == "soft")
    return mdp, sample(mdp, pi, episodes=episodes, max_steps=max_steps, seed=seed, demo_id=run_id)
