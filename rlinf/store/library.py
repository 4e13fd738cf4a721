"""The run library: stored runs listed, summarised, exported, imported, deleted and restored.

Everything the ``runs`` CLI and the dashboard's run library page do with the run store, so both
behave alike. Imports are untrusted input: a file is parsed strictly and in streaming fashion
(:mod:`rlinf.store.export`), its values held to the bounds training has, and written in one
transaction: all or nothing, even if the process is killed. Exports and overlays read the store
in batches or as bin means, so memory stays bounded whatever a run's size.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from datetime import datetime
from typing import Any, BinaryIO

import numpy as np

from rlinf.core import labels, settings
from rlinf.core.algorithms import AgentState
from rlinf.core.config import ALGOS, MAX_SEED, TWEAK_FIELDS, ConfigError, TrainConfig, tweak_fields
from rlinf.core.envs import CellEdit
from rlinf.core.history import EPISODE_FIELDS, TAIL_EPISODES, History
from rlinf.core.ids import IdError, check_label, check_run_id
from rlinf.core.labels import ALGO_NAMES
from rlinf.core.mdp import EnvError, check_env_id
from rlinf.core.training import TrainingRun, build_world, hyper_of, q_table, train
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
from rlinf.store.runstore import DuplicateRow, Importer, RunRecord, RunStore

CONTINUABLE = ("interrupted", "stopped", "error")
"""Statuses a stored run can be continued from (an ``error`` run, e.g. a locked store or a full
disk, still has a consistent last chunk; :func:`restore_run` checks that it does)."""
CHUNK_EPISODES = 50
"""Episodes per stored chunk of :func:`train_and_save` (``training.train``'s default chunk)."""
MAX_IMPORT_RUNS = 1000
"""Most runs one import may create, and one dashboard session's imports together (each costs a
few queries and a little memory)."""
MAX_IMPORT_ROWS = settings.later(settings.whole, "RLINF_MAX_IMPORT_ROWS", 2_000_000)
"""Most episode rows one import may create, and one dashboard session's imports together
(RLINF_MAX_IMPORT_ROWS): the file's size bounds nothing, a 295 kB Parquet file holds 5 M rows."""
MAX_IMPORTED_ROWS = settings.later(settings.whole, "RLINF_MAX_IMPORTED_ROWS", 20_000_000)
"""Most rows all imported runs of a store may hold together (RLINF_MAX_IMPORTED_ROWS)."""
OVERLAY_POINTS = 2000
"""Most episodes per seed an overlay reads; longer runs are read as means over bins."""
OVERLAY_ROWS = 200_000
"""Most values (seeds x points) an overlay reads per run: many seeds mean fewer points."""
"""Stored parameter events and the Hyper fields they set (ε: constant from then on)."""
SORT_KEYS = ("created", "label", "env", "algo", "beta", "episodes_done", "status")
_MAX_NAME = 200


class LibraryError(ValueError):
    """A request the library cannot carry out (unknown run, bad file, ...); one line."""


def open_store(path: str | os.PathLike | None = None, *, create: bool = True) -> RunStore:
    """The run store at ``path`` ($RLINF_DB or the per-user default), cut-off runs marked (a
    read-only store is opened for reading). ``create=False`` (a command that only reads or
    changes stored runs): LibraryError instead of leaving a new, empty store file behind."""
    path = path or RunStore.default_path()
    if not create and not os.path.exists(path):
        raise LibraryError(f"no run store at {path}: nothing has been saved there yet")
    store = RunStore(path)
    store.mark_interrupted()
    return store


# ---------------------------------------------------------------- listing
def run_row(record: RunRecord) -> dict[str, Any]:
    """One run as a table row: what the CLI list and the library page show."""
    c = record.config
    return {
        "run_id": record.run_id,
        "label": record.label,
        "env": record.env,
        "algo": record.algo,
        "beta": float(c["beta"]) if record.algo == "soft" and "beta" in c else None,
        "epsilon": epsilon_schedule(c),
        "seeds": int(c["seeds"]),
        "episodes_done": record.episodes_done,
        "episodes": int(c["episodes"]),
        "status": record.status,
        "created": record.created,
    }


def current_row(store: RunStore, record: RunRecord) -> dict[str, Any]:
    """:func:`run_row` with the label as it is now (its tweaks and edits included, as the
    dashboard shows it) and ``changes``, what was done to the run ('' if nothing)."""
    events, row = store.events(record.run_id), run_row(record)
    row["changes"] = labels.changes_summary(events)
    row["beta_shown"], row["epsilon"] = _as_changed(row, events)
    try:
        config = TrainConfig.from_dict(record.config)
        config.validate()
        custom = (
            "" if record.label == labels.default_label(config) else record.label
        )  # the dashboard stores the default
        row["label"] = labels.run_label(config, events, custom)
    except (TypeError, ValueError, KeyError):  # a config this version cannot read: the stored label is all there is
        pass
    return row


def _as_changed(row: dict[str, Any], events: Sequence[dict]) -> tuple[str, str]:
    """β and ε as the run has had them: β's values in turn (``1→10``; '' without β), the ε
    schedule followed by the values ε was fixed at (``0.9→0.1 (−0.001/ep), then 0.05``)."""

    def trail(param: str, first: list[float]) -> list[float]:
        for e in events:
            if e["param"] == param and float(e["value"]) not in first[-1:]:
                first.append(float(e["value"]))
        return first

    beta = "" if row["beta"] is None else labels._trail(trail("beta", [row["beta"]]))
    fixed = trail("epsilon", [])
    return beta, row["epsilon"] + (f", then {labels._trail(fixed)}" if fixed else "")


def epsilon_schedule(config: dict) -> str:
    """ε_start→ε_end (−decay/ep), or one number when ε is constant."""
    start, end = config.get("eps_start"), config.get("eps_end", config.get("eps_start"))
    if start is None:
        return ""
    if start == end:
        return f"{start:g}"
    decay = config.get("eps_decay")
    return f"{start:g}→{end:g}" + (f" (−{decay:g}/ep)" if decay else "")


def filter_rows(
    rows: Sequence[dict], text: str = "", statuses: Sequence[str] = (), envs: Sequence[str] = ()
) -> list[dict]:
    """Rows whose id, label, env, algorithm (as the CLI spells it or by the name the table shows)
    or changes (``row["changes"]``, if present) contain ``text`` (any case), in these statuses/envs."""
    needle = text.strip().lower()
    return [
        r
        for r in rows
        if (not statuses or r["status"] in statuses)
        and (not envs or r["env"] in envs)
        and (not needle or any(needle in str(t).lower() for t in _searched(r)))
    ]


def _searched(row: dict) -> tuple:
    return (
        row["run_id"],
        row["label"],
        row["env"],
        row["algo"],
        ALGO_NAMES.get(row["algo"], row["algo"]),
        row.get("changes", ""),
    )


def sort_rows(rows: Sequence[dict], key: str = "created", descending: bool = False) -> list[dict]:
    """Rows sorted by one column (missing β last either way)."""
    if key not in SORT_KEYS:
        raise LibraryError(f"cannot sort by {key!r}: choose one of {', '.join(SORT_KEYS)}")
    present = [r for r in rows if r[key] is not None]
    missing = [r for r in rows if r[key] is None]
    return sorted(present, key=lambda r: (r[key], r["run_id"]), reverse=descending) + missing


def list_text(store: RunStore) -> str:
    """The ``runs list`` table."""
    rows = [current_row(store, r) for r in store.list_runs()]
    if not rows:
        return f"no runs in {store.path}"
    header = ("id", "label", "env", "algo", "beta", "seeds", "episodes", "status", "created")
    lines = [header] + [
        (
            r["run_id"],
            r["label"],
            r["env"],
            r["algo"],
            r["beta_shown"],
            str(r["seeds"]),
            f"{r['episodes_done']}/{r['episodes']}",
            r["status"],
            r["created"].astimezone().strftime("%Y-%m-%d %H:%M"),
        )
        for r in rows
    ]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip() for line in lines)


def show_text(store: RunStore, run_id: str) -> str:
    """The ``runs show`` report: config, status, events and the recent mean return."""
    record = _record(store, run_id)
    history = load_histories(store, [run_id])[run_id]
    label = current_row(store, record)["label"]  # as it is now, as `runs list` shows it
    lines = [f"run      {record.run_id}" + (f"  ({label})" if label else "")]
    lines.append(f"status   {record.status}" + (f": {record.error}" if record.error else ""))
    lines.append(
        f"episodes {record.episodes_done}/{record.config['episodes']} per seed, {record.config['seeds']} seed(s)"
    )
    lines.append(f"created  {_stamp(record.created)}   updated {_stamp(record.updated)}")
    lines.append("config   " + json.dumps(record.config, sort_keys=True))
    tail = tail_return(history)
    if tail is not None:
        n = min(TAIL_EPISODES, history.n)
        lines.append(f"mean return of the last {n} episodes (over seeds) {tail:.2f}")
    events = store.events(run_id)
    lines.append(f"events   {len(events) or 'none'}")
    lines += [f"  episode {e['episode']}: {e['param']} = {e['value']}" for e in events]
    return "\n".join(lines)


def tail_return(history: History, n: int = TAIL_EPISODES) -> float | None:
    """Mean return over seeds of the last ``n`` episodes; None before the first episode."""
    return float(history.tail_mean(n).mean()) if history.n else None


# ---------------------------------------------------------------- histories
def histories(columns: dict[str, np.ndarray]) -> dict[str, History]:
    """Stored columns (``RunStore.episodes``) as one History per run, in the columns' run order.

    A run whose seeds have different episode counts is cut to the shortest (a chunk holds every
    seed, so this only happens to files written elsewhere).
    """
    run_ids = columns["run_id"]
    out: dict[str, History] = {}
    for run_id in dict.fromkeys(run_ids.tolist()):
        rows = {k: v[run_ids == run_id] for k, v in columns.items()}
        seeds, counts = np.unique(rows["seed"], return_counts=True)
        n = int(counts.min())
        keep = np.concatenate([np.flatnonzero(rows["seed"] == s)[:n] for s in seeds])
        rows = {k: v[keep] for k, v in rows.items()}
        shape = (len(seeds), n)
        out[run_id] = History.from_arrays(
            returns=rows["return"].reshape(shape),
            lengths=rows["length"].reshape(shape),
            truncated=rows["truncated"].reshape(shape),
            entropy=rows["entropy"].reshape(shape),
            **{name: rows[name][:n] for name in EPISODE_FIELDS},
        )
    return out


def load_histories(store: RunStore, run_ids: Sequence[str]) -> dict[str, History]:
    """The stored runs' rows as Histories (empty before a first chunk), for ``curves_figure``."""
    records = {run_id: _record(store, run_id) for run_id in dict.fromkeys(run_ids)}
    found = histories(store.episodes(list(records)))
    return {run_id: found.get(run_id) or History(int(r.config["seeds"]), 1) for run_id, r in records.items()}


def overlay_stride(
    sizes: Sequence[tuple[int, int]], max_points: int = OVERLAY_POINTS, max_rows: int = OVERLAY_ROWS
) -> int:
    """Episodes per point for runs of these (episodes done, seeds): each gets at most
    ``max_points`` points per seed and ``max_rows`` values in all (one stride for all of them,
    so they share an x axis)."""
    strides = [math.ceil(done / max(1, min(max_points, max_rows // max(1, seeds)))) for done, seeds in sizes]
    return max([1, *strides])


def overlay_history(store: RunStore, run_id: str, stride: int = 1) -> History:
    """A stored run's curve for an overlay: its full History for ``stride`` 1, else the means
    over bins of ``stride`` episodes (one History column per whole bin, computed in SQLite), so
    a run of any size costs seeds x episodes / stride values. Draw column i at episode i x stride."""
    if stride == 1:
        return load_histories(store, [run_id])[run_id]
    record = _record(store, run_id)
    bins = store.episode_bins(run_id, stride)
    seeds = np.unique(bins["seed"])
    n = record.episodes_done // stride  # whole bins only: every seed has all of them
    keep = bins["bin"] < n
    if keep.sum() != len(seeds) * n:
        raise LibraryError(
            f"run {run_id!r}: its stored rows do not cover {record.episodes_done} episodes of every seed"
        )
    shape = (len(seeds), n)
    return History.from_arrays(
        returns=bins["return"][keep].reshape(shape),
        lengths=np.rint(bins["length"][keep]).astype(np.int64).reshape(shape),
        truncated=bins["truncated"][keep].reshape(shape) >= 0.5,
        entropy=bins["entropy"][keep].reshape(shape),
        **{name: bins[name][keep][:n] for name in EPISODE_FIELDS},
    )


def episodes_csv_file(store: RunStore, run_ids: Sequence[str]) -> io.BytesIO:
    """The episodes CSV as an in-memory file for a download, written chunk by chunk, so the
    peak is about the file's size (no second copy as text)."""
    out = io.BytesIO()
    for chunk in episodes_csv_chunks(store, run_ids):
        out.write(chunk.encode())
    out.seek(0)
    return out


# ---------------------------------------------------------------- export
def episodes_csv_chunks(store: RunStore, run_ids: Sequence[str]) -> Iterator[str]:
    """The runs' rows in the episodes-CSV contract, runs in the given order, as text chunks of
    at most a batch of rows each (bounded memory)."""
    return csv_chunks(EPISODE_COLUMNS, episode_tables(store, run_ids))


def episode_tables(store: RunStore, run_ids: Sequence[str]) -> Iterator[dict[str, np.ndarray]]:
    """The runs' rows in the episodes-CSV columns, runs in the given order, a batch at a time
    (the CSV and the Parquet exports alike)."""
    run_ids = _existing(store, run_ids)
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
    for run_id in _existing(store, run_ids):
        record = store.get_run(run_id)
        state = store.load_state(run_id)
        if state is None:
            why = "imported runs carry only episodes" if record.status == "imported" else "no chunk was saved yet"
            raise LibraryError(f"run {run_id!r} has no stored Q-table ({why})")
        config, _ = _world_config(store, record)
        tables.append(q_table(run_id, config, state.q, build_world(config)))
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


# ---------------------------------------------------------------- import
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

    def feed(imp: Importer) -> list[str]:
        runs: dict[str, tuple[str, str]] = {}
        rows_seen = 0
        for first, batch in episode_batches(data, max_bytes=max_bytes):
            rows_seen += len(batch["seed"])
            if rows_seen > limit:  # before this batch is written
                raise TableFileError(
                    f"the file holds more than {limit:,} rows, the most this import may create ({why}): "
                    "import it in parts"
                )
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
        worlds: dict[str, None] = {}
        for run_id, (env, algo) in runs.items():
            config, done, events = _imported_config(imp, run_id, env, algo, worlds)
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
    imp: Importer, run_id: str, env: str, algo: str, worlds: dict[str, None]
) -> tuple[dict[str, Any], int, list[dict]]:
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
        events += [
            {"episode": int(i) + 1, "param": param, "value": float(values[i + 1])} for i in np.flatnonzero(changed)
        ]
    events.sort(key=lambda e: e["episode"])  # stable: at one episode, ε, α, β in that order
    try:
        TrainConfig.from_dict(config).validate()
        if env not in worlds:
            build_world(TrainConfig(env=env))
            worlds[env] = None
    except (ConfigError, EnvError) as exc:
        raise TableFileError(f"run {run_id}: {exc}") from None
    return config, count0, events


_EPS_TOL = 1e-9
"""How far a row's ε may be from the schedule rebuilt from the rows and still follow it."""


def _epsilon_schedule(eps: np.ndarray) -> tuple[float, float, float, list[dict]]:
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
    return start, end, decay, [{"episode": int(i), "param": "epsilon", "value": float(eps[i])} for i in tweaks]


def _check_name(column: str, value: str) -> None:
    if len(value) > _MAX_NAME or not value.isprintable():
        raise TableFileError(f"column {column}: {_shown(value)} is not a plain name of at most {_MAX_NAME} characters")


def _shown(value: str) -> str:
    return repr(value[:40].encode("unicode_escape").decode())


# ---------------------------------------------------------------- changes
def rename_run(store: RunStore, run_id: str, label: str) -> None:
    """Set a run's label (one printable line, at most 200 characters)."""
    try:
        label = check_label(label)
    except IdError as exc:
        raise LibraryError(str(exc)) from None
    _record(store, run_id)
    store.rename(run_id, label)


def delete_runs(store: RunStore, run_ids: Sequence[str]) -> int:
    """Delete runs with all their rows; refuses (deleting nothing) unknown or training runs."""
    records = [_record(store, run_id) for run_id in dict.fromkeys(run_ids)]
    busy = [r.run_id for r in records if r.status in ("running", "paused")]
    if busy:
        raise LibraryError(f"run(s) {', '.join(map(repr, busy))} are still training: stop them first")
    return store.delete([r.run_id for r in records])


# ---------------------------------------------------------------- training
def train_and_save(
    config: TrainConfig,
    store: RunStore,
    run_id: str,
    *,
    label: str = "",
    on_chunk: Callable[[TrainingRun], bool] | None = None,
    start: TrainingRun | None = None,
) -> TrainingRun:
    """``training.train`` with each chunk written to the store (one transaction per chunk).

    The world is built (``start``, or ``TrainingRun.start``) before the run is created, so a bad
    env or config raises with nothing stored. ``start`` is a fresh run of ``config`` built by the caller."""
    run = start if start is not None else TrainingRun.start(config, run_id)
    store.create_run(run_id, config.to_dict(), label=label)
    saved = 0

    def save(run: TrainingRun) -> bool:
        nonlocal saved
        store.append_chunk(
            run.run_id,
            run.episode_table(saved),
            q=run.state.q,
            rng=run.state.rng,
            visits=run.state.visits,
            episodes_done=run.episodes_done,
        )
        saved = run.episodes_done
        return on_chunk(run) if on_chunk is not None else True

    try:
        train(config, chunk_episodes=CHUNK_EPISODES, on_chunk=save, start=run)
    except KeyboardInterrupt:
        store.set_status(run_id, "stopped")
        raise
    except Exception as exc:
        store.set_status(run_id, "error", f"{type(exc).__name__}: {exc}")
        raise
    store.set_status(run_id, "done" if run.episodes_done >= config.episodes else "stopped")
    return run


def distinct_run_ids(configs: Sequence[TrainConfig]) -> list[str]:
    """The default run ids of ``configs``, or ConfigError naming any given twice (a β repeated);
    needs no store, so it is checked before one is opened."""
    run_ids = [config.default_run_id() for config in configs]
    twice = sorted({r for r in run_ids if run_ids.count(r) > 1})
    if twice:
        raise ConfigError(f"the sweep trains run(s) {', '.join(map(repr, twice))} twice: give each beta once")
    return run_ids


def check_new_runs(store: RunStore, configs: Sequence[TrainConfig]) -> list[str]:
    """The default run ids of ``configs`` (what a sweep's ``--save`` stores), or ConfigError naming
    those already in the store or given twice, so a save can be refused before anything trains."""
    run_ids = distinct_run_ids(configs)
    stored = {record.run_id for record in store.list_runs()}
    taken = [r for r in run_ids if r in stored]
    if taken:
        raise ConfigError(
            f"run(s) {', '.join(map(repr, taken))} already in the run store {store.path}: delete them "
            "(rlinf runs delete ID ...), sweep with another --seed, or set RLINF_DB to another store; "
            "nothing was trained"
        )
    return run_ids


def save_trained(store: RunStore, run: TrainingRun, *, label: str = "") -> None:
    """A run trained elsewhere (a sweep's config, whole) kept in the store in one chunk, done."""
    store.create_run(run.run_id, run.config.to_dict(), label=label)
    store.append_chunk(
        run.run_id,
        run.episode_table(),
        q=run.state.q,
        rng=run.state.rng,
        visits=run.state.visits,
        episodes_done=run.episodes_done,
    )
    store.set_status(run.run_id, "done" if run.episodes_done >= run.config.episodes else "stopped")


def restore_run(store: RunStore, run_id: str) -> TrainingRun:
    """Rebuild a stored run as it was after its last saved chunk, to train it further.

    Config, rows, Q/RNG/visit state and the parameter and world changes recorded as events give
    back exactly the TrainingRun that was training, so continuing yields the rows it would have made.
    """
    record = _record(store, run_id)
    if record.status not in CONTINUABLE:
        raise LibraryError(
            f"run {run_id!r} is {record.status}: only {', '.join(CONTINUABLE[:-1])} or {CONTINUABLE[-1]} "
            "runs can be continued"
        )
    if record.episodes_done >= int(record.config["episodes"]):
        raise LibraryError(f"run {run_id!r} has already trained all its episodes")
    config, edits = _world_config(store, record)
    config.validate()
    state = store.load_state(run_id)
    if state is None:
        return TrainingRun.start(config, run_id)
    mdp = build_world(config)
    hyper = hyper_of(config, mdp)
    events = store.events(run_id)
    for event in events:
        if event["param"] in TWEAK_FIELDS:
            hyper = replace(hyper, **tweak_fields({event["param"]: event["value"]}))
    history = load_histories(store, [run_id])[run_id]
    n_seeds = len(config.seed_list)
    if history.n != state.episodes_done or history.n_seeds != n_seeds or state.q.shape[0] != n_seeds:
        raise LibraryError(
            f"run {run_id!r}: its stored rows ({history.n} episodes x {history.n_seeds} seeds) do not "
            f"match its saved state ({state.episodes_done} x {n_seeds}); it can be viewed, not continued"
        )
    if state.q.shape[1:] != (mdp.n_states, mdp.n_actions):
        raise LibraryError(f"run {run_id!r}: its stored Q-table does not fit {config.env}; it cannot be continued")
    agent = AgentState(q=state.q, rng=state.rng, visits=state.visits, episode=state.episodes_done)
    return TrainingRun(
        config=config,
        run_id=run_id,
        mdp=mdp,
        hyper=hyper,
        state=agent,
        history=history,
        world_rev=len(edits),
        events=events,
    )


def world_config(store: RunStore, run_id: str) -> TrainConfig:
    """The config of a stored run with every world edit it has seen, i.e. the world it trains on now."""
    return _world_config(store, _record(store, run_id))[0]


def _world_config(store: RunStore, record: RunRecord) -> tuple[TrainConfig, list[CellEdit]]:
    """The run's config with the world edits of its events applied, and those edits."""
    try:
        config = TrainConfig.from_dict(record.config)
        edits = [CellEdit(**json.loads(e["value"])) for e in store.events(record.run_id) if e["param"] == "edit"]
    except (TypeError, ValueError) as exc:
        raise LibraryError(f"run {record.run_id!r}: its stored config or world edits are damaged ({exc})") from None
    return config.with_(edits=config.edits + tuple(edits)), edits


# ---------------------------------------------------------------- helpers
def _exists(store: RunStore, run_id: str) -> bool:
    try:
        store.get_run(run_id)
    except KeyError:
        return False
    return True


def _record(store: RunStore, run_id: str) -> RunRecord:
    try:
        return store.get_run(run_id)
    except KeyError:
        raise LibraryError(f"no run {run_id!r} in the run store {store.path}") from None


def _existing(store: RunStore, run_ids: Sequence[str]) -> list[str]:
    run_ids = list(dict.fromkeys(run_ids))
    if not run_ids:
        raise LibraryError("no runs given")
    for run_id in run_ids:
        _record(store, run_id)
    return run_ids


def _stamp(moment: datetime) -> str:
    return moment.astimezone().strftime("%Y-%m-%d %H:%M:%S")
