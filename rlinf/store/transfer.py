"""Moving runs in and out of the run store: the episodes and Q-table exports (CSV or Parquet,
written in batches, so memory stays bounded whatever a run's size) and the import of an episodes
file exported earlier. Imports are untrusted input: a file is parsed strictly and in streaming
fashion (:mod:`rlinf.store.export`), held to the row and run caps below, its env ids checked before
anything is built, its values held to the bounds training has, and written in one transaction:
all or nothing, even if the process is killed.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterator, Sequence
from typing import Any, BinaryIO

import numpy as np

from rlinf.core import settings
from rlinf.core.config import ALGOS, MAX_SEED, ConfigError, TrainConfig
from rlinf.core.events import Event
from rlinf.core.ids import IdError, check_run_id
from rlinf.core.mdp import EnvError, check_env_id
from rlinf.core.training import build_mdp, q_table
from rlinf.store.catalog import LibraryError, edited_config, existing_ids
from rlinf.store.export import (
    EPISODE_COLUMNS,
    MAX_IMPORT_BYTES,
    Q_COLUMNS,
    TableFileError,
    concat,
    csv_chunks,
    episode_batches,
    to_csv_text,
    writable_target,
    write_tables,
)
from rlinf.store.runstore import DuplicateRow, Importer, RunStore

MAX_IMPORT_RUNS = 1000
"""Most runs one import may create, and one dashboard session's imports together (each costs a
few queries and a little memory)."""
MAX_IMPORT_ROWS = settings.later(settings.whole, "RLINF_MAX_IMPORT_ROWS", 2_000_000)
"""Most episode rows one import may create, and one dashboard session's imports together
(RLINF_MAX_IMPORT_ROWS): the file's size bounds nothing, a 295 kB Parquet file holds 5 M rows."""
MAX_IMPORTED_ROWS = settings.later(settings.whole, "RLINF_MAX_IMPORTED_ROWS", 20_000_000)
"""Most rows all imported runs of a store may hold together (RLINF_MAX_IMPORTED_ROWS)."""
_MAX_NAME = 200


def episodes_csv_file(store: RunStore, run_ids: Sequence[str]) -> io.BytesIO:
    """The episodes CSV as an in-memory file for a download, written chunk by chunk, so the
    peak is about the file's size (no second copy as text)."""
    out = io.BytesIO()
    for chunk in episodes_csv_chunks(store, run_ids):
        out.write(chunk.encode())
    out.seek(0)
    return out


def episodes_csv_chunks(store: RunStore, run_ids: Sequence[str]) -> Iterator[str]:
    """The runs' rows in the episodes-CSV contract, runs in the given order, as text chunks of
    at most a batch of rows each (bounded memory)."""
    return csv_chunks(EPISODE_COLUMNS, episode_tables(store, run_ids))


def episode_tables(store: RunStore, run_ids: Sequence[str]) -> Iterator[dict[str, np.ndarray]]:
    """The runs' rows in the episodes-CSV columns, runs in the given order, a batch at a time
    (the CSV and the Parquet exports alike)."""
    run_ids = existing_ids(store, run_ids)
    return ({c: batch[c] for c in EPISODE_COLUMNS} for batch in store.iter_episodes(run_ids))


def episodes_parquet(store: RunStore, run_ids: Sequence[str]) -> bytes:
    """The episodes-CSV rows and columns as Parquet bytes (a download); pyarrow loads only here."""
    from rlinf.store.parquet import parquet_bytes

    return parquet_bytes(EPISODE_COLUMNS, episode_tables(store, run_ids))


def episodes_csv(store: RunStore, run_ids: Sequence[str]) -> str:
    """The runs' rows in the episodes-CSV contract as one text (small selections; files and
    downloads use :func:`episodes_csv_chunks`)."""
    return "".join(episodes_csv_chunks(store, run_ids))


def q_csv(store: RunStore, run_ids: Sequence[str]) -> str:
    """The runs' latest stored Q-tables in the Q-table-CSV contract."""
    return to_csv_text(Q_COLUMNS, q_tables(store, run_ids))


def q_tables(store: RunStore, run_ids: Sequence[str]) -> dict[str, np.ndarray]:
    """The runs' latest stored Q-tables in the Q-table-CSV columns, stacked."""
    tables = []
    for run_id in existing_ids(store, run_ids):
        record = store.get_run(run_id)
        state = store.load_state(run_id)
        if state is None:
            why = "imported runs carry only episodes" if record.status == "imported" else "no chunk was saved yet"
            raise LibraryError(f"run {run_id!r} has no stored Q-table ({why})")
        config, _ = edited_config(store, record)
        tables.append(q_table(run_id, config, state.q, build_mdp(config)))
    return concat(tables, Q_COLUMNS)


def export_runs(
    store: RunStore, run_ids: Sequence[str], out: str | os.PathLike, q_out: str | os.PathLike | None = None
) -> None:
    """Write the runs' episodes CSV as it is read (and the Q-table CSV, checked before the
    episodes are written); each file appears whole or not at all, as Parquet when its name ends
    in .parquet."""
    for target in (out, q_out):
        if target is not None:
            writable_target(target)
    q = q_tables(store, run_ids) if q_out is not None else None
    write_tables(out, EPISODE_COLUMNS, episode_tables(store, run_ids))
    if q_out is not None:
        write_tables(q_out, Q_COLUMNS, [q])


def import_csv(
    store: RunStore,
    data: bytes | str | os.PathLike | BinaryIO,
    *,
    max_bytes: int = MAX_IMPORT_BYTES,
    max_rows: int = MAX_IMPORT_ROWS,
    max_runs: int = MAX_IMPORT_RUNS,
) -> list[str]:
    """Import every run of an episodes CSV exported earlier, all or nothing; return their ids.

    The file is read in batches straight into one store transaction. Each run's config is
    rebuilt from its rows (env, algo, seeds, episodes, and α, γ, β, ε of its first episode) and
    validated like a training config; its status is ``imported``. Rows and runs are counted
    before each batch is written: more than ``max_rows`` rows (or than the store's imported runs
    may still hold, MAX_IMPORTED_ROWS) or ``max_runs`` runs refuse the whole file.
    """
    room = MAX_IMPORTED_ROWS - imported_rows(store)
    limit, why = (max_rows, "per import") if max_rows <= room else (room, "left of RLINF_MAX_IMPORTED_ROWS")
    if limit <= 0:
        raise LibraryError(
            f"the run store's imported runs already hold {MAX_IMPORTED_ROWS - room:,} rows, the most "
            f"imports may keep (RLINF_MAX_IMPORTED_ROWS = {MAX_IMPORTED_ROWS:,}): delete some first; "
            "nothing was imported"
            if room <= 0
            else "this session has imported as many rows as it may; nothing was imported"
        )

    too_many = f"the file holds more than {limit:,} rows, the most this import may create ({why}): import it in parts"

    def feed(imp: Importer) -> list[str]:
        runs: dict[str, tuple[str, str]] = {}
        rows_seen = 0
        # a Parquet file says its row count in its footer: over the limit, it is refused before a row is read
        for first, batch in episode_batches(data, max_bytes=max_bytes, max_rows=(limit, too_many)):
            rows_seen += len(batch["seed"])
            if rows_seen > limit:  # before this batch is written
                raise TableFileError(too_many)
            _check_values(batch, first)
            names, first_at, inverse = np.unique(batch["run_id"], return_index=True, return_inverse=True)
            order = np.argsort(inverse, kind="stable")
            groups = np.split(order, np.cumsum(np.bincount(inverse, minlength=len(names)))[:-1])
            for k in np.argsort(first_at):  # runs in the order the file first names them
                where, run_id = groups[k], names[k]
                rows = {name: v[where] for name, v in batch.items()}
                if run_id not in runs:
                    if len(runs) >= max_runs:
                        raise TableFileError(
                            f"the file holds more than {max_runs:,} runs, the most this import may create: "
                            "import it in parts"
                        )
                    runs[run_id] = _new_import(imp, run_id, rows)
                for j, name in enumerate(("env", "algo")):
                    others = set(rows[name].tolist()) - {runs[run_id][j]}
                    if others:
                        values = ", ".join(sorted(others | {runs[run_id][j]}))
                        raise TableFileError(f"run {run_id}: column {name} has several values ({values})")
                try:
                    imp.add_rows(run_id, rows)
                except DuplicateRow as dup:
                    raise TableFileError(
                        f"duplicate row {first + int(where[dup.index])}: run {run_id}, "
                        f"seed {dup.seed}, episode {dup.episode}"
                    ) from None
        built_envs: dict[str, None] = {}
        for run_id, (env, algo) in runs.items():
            config, done, events = _imported_config(imp, run_id, env, algo, built_envs)
            imp.finish(run_id, config, done, events)
        return list(runs)

    return store.import_runs(feed)


def imported_rows(store: RunStore) -> int:
    """Episode rows the store's imported runs hold together (what MAX_IMPORTED_ROWS bounds)."""
    return sum(r.episodes_done * int(r.config["seeds"]) for r in store.list_runs() if r.status == "imported")


def _new_import(imp: Importer, run_id: str, rows: dict[str, np.ndarray]) -> tuple[str, str]:
    """Check a run id met for the first time and record the run; its (env, algo)."""
    try:
        check_run_id(run_id)
    except IdError as exc:
        raise TableFileError(f"column run_id: {exc}") from None
    if imp.exists(run_id):
        raise LibraryError(
            f"run(s) {run_id!r} already in the run store: delete them first, or change their run_id "
            "in the file; nothing was imported"
        )
    env, algo = rows["env"][0], rows["algo"][0]
    _check_name("env", env)
    try:
        check_env_id(env)  # before anything is built: an id may name a module to import
    except EnvError as exc:
        raise TableFileError(f"run {run_id}: {exc}") from None
    if algo not in ALGOS:
        raise TableFileError(f"run {run_id}: unknown algo {_shown(algo)}; expected one of {', '.join(ALGOS)}")
    imp.create(run_id, {"env": env, "algo": algo, "seeds": 0, "seed": 0, "episodes": 0})
    return env, algo


def _check_values(batch: dict[str, np.ndarray], first: int) -> None:
    """Every row's values within the bounds training has; TableFileError naming the first bad row."""
    beta = batch["beta"]
    checks = (
        ("seed", (batch["seed"] >= 0) & (batch["seed"] <= MAX_SEED), f"in 0..{MAX_SEED}"),
        ("episode", batch["episode"] >= 0, ">= 0"),
        ("length", batch["length"] >= 0, ">= 0"),
        ("world_rev", batch["world_rev"] >= 0, ">= 0"),
        ("alpha", (batch["alpha"] > 0) & (batch["alpha"] <= 1), "in (0, 1]"),
        ("gamma", (batch["gamma"] >= 0) & (batch["gamma"] <= 1), "in [0, 1]"),
        ("epsilon", (batch["epsilon"] >= 0) & (batch["epsilon"] <= 1), "in [0, 1]"),
        ("beta", np.isnan(beta) | (beta > 0), "> 0 (or empty)"),
    )
    for name, ok, bound in checks:
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise TableFileError(f"column {name}, row {first + i}: {batch[name][i]} is not {bound}")
    for value in np.unique(beta[~np.isnan(beta)]):  # the same β bounds as training
        try:
            TrainConfig(algo="soft", beta=float(value)).validate()
        except ConfigError as exc:
            i = int(np.flatnonzero(beta == value)[0])
            raise TableFileError(f"column beta, row {first + i}: {exc}") from None


def _imported_config(
    imp: Importer, run_id: str, env: str, algo: str, built_envs: dict[str, None]
) -> tuple[dict[str, Any], int, list[Event]]:
    """A run's starting config rebuilt from its stored rows, validated like training's, its
    episodes per seed and its α, β and ε changes as events (read from the first seed's rows, where
    those values change); TableFileError if the rows do not form one run."""
    spans = imp.seed_spans(run_id)
    seed0, count0 = spans[0][0], spans[0][1]
    for seed, count, lo, hi in spans:  # rows are distinct (duplicates were refused): count them
        if lo != 0:
            raise TableFileError(
                f"run {run_id}, seed {seed}: its episodes start at {lo}; every seed needs episodes 0, 1, 2, ..."
            )
        if hi != count - 1:
            raise TableFileError(
                f"run {run_id}, seed {seed}: {hi + 1 - count} of its episodes 0..{hi} are missing "
                f"(it has {count} rows); every seed needs each episode 0..n-1"
            )
        if count != count0:
            raise TableFileError(
                f"run {run_id}: seed {seed} has {count} episodes but seed {seed0} has {count0}; "
                "every seed needs the same number of episodes"
            )
    first = imp.row(run_id, seed0, 0)
    columns = imp.seed_columns(run_id, seed0, ("alpha", "beta", "epsilon"))
    eps_start, eps_end, eps_decay, events = _epsilon_schedule(columns["epsilon"])
    config: dict[str, Any] = {
        "env": env,
        "algo": algo,
        "seeds": len(spans),
        "seed": seed0,
        "episodes": count0,
        "alpha": first["alpha"],
        "gamma": first["gamma"],
        "eps_start": eps_start,
        "eps_end": eps_end,
    }
    if eps_start > eps_end and eps_decay != TrainConfig.eps_decay:
        config["eps_decay"] = eps_decay
    if first["beta"] is not None:
        config["beta"] = first["beta"]
    for param in ("alpha", "beta"):
        values = columns[param]
        changed = (values[1:] != values[:-1]) & ~(np.isnan(values[1:]) & np.isnan(values[:-1]))
        events += [Event.tweak(int(i) + 1, param, values[i + 1]) for i in np.flatnonzero(changed)]
    events.sort(key=lambda e: e.episode)  # stable: at one episode, ε, α, β in that order
    try:
        TrainConfig.from_dict(config).validate()
        if env not in built_envs:
            build_mdp(TrainConfig(env=env))
            built_envs[env] = None
    except (ConfigError, EnvError) as exc:
        raise TableFileError(f"run {run_id}: {exc}") from None
    return config, count0, events


_EPS_TOL = 1e-9
"""How far a row's ε may be from the schedule rebuilt from the rows and still follow it."""


def _epsilon_schedule(eps: np.ndarray) -> tuple[float, float, float, list[Event]]:
    """``(eps_start, eps_end, eps_decay, events)`` that give these per-episode ε values: the
    schedule ``max(eps_start - episode x eps_decay, eps_end)`` read off the rows (start from the
    first, decay from the first step, the floor where the decline stops), then an ``epsilon``
    event wherever the rows leave it (a tweak, constant from then on) and at each later change."""
    n, start = len(eps), float(eps[0])
    decay = float(f"{start - eps[1]:.12g}") if n > 1 and eps[1] < start else 0.0
    line = start - np.arange(n) * decay
    off = np.flatnonzero(np.abs(eps - line) > _EPS_TOL)
    k = int(off[0]) if off.size else n  # the first episode off the decline
    end = float(eps[k - 1])
    if k < n and eps[k] > line[k] + _EPS_TOL and eps[k] <= eps[k - 1] + _EPS_TOL:  # the floor
        end = float(eps[k])
        flat = np.flatnonzero(np.abs(eps[k:] - end) > _EPS_TOL)
        k = k + int(flat[0]) if flat.size else n
    decay = decay or TrainConfig.eps_decay  # no decline seen: start = end, the decay does nothing
    tweaks = [k, *(np.flatnonzero(eps[k + 1 :] != eps[k:-1]) + k + 1)] if k < n else []
    return start, end, decay, [Event.tweak(int(i), "epsilon", eps[i]) for i in tweaks]


def _check_name(column: str, value: str) -> None:
    if len(value) > _MAX_NAME or not value.isprintable():
        raise TableFileError(f"column {column}: {_shown(value)} is not a plain name of at most {_MAX_NAME} characters")


def _shown(value: str) -> str:
    return repr(value[:40].encode("unicode_escape").decode())
