"""The run library: stored runs listed, summarised, exported, imported, deleted and restored.

Everything the ``runs`` CLI and the dashboard's run library page do with the run store, so both
behave alike. Imports are untrusted input: a file is parsed strictly (:mod:`rlinf.export`),
checked as a whole, and written all or nothing.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import replace
from datetime import datetime
from typing import Any

import numpy as np

from rlinf.algorithms import AgentState
from rlinf.config import ALGOS, TrainConfig
from rlinf.envs import CellEdit
from rlinf.export import (
    EPISODE_COLUMNS,
    MAX_IMPORT_BYTES,
    Q_COLUMNS,
    CsvError,
    concat,
    read_episodes_csv,
    to_csv_text,
    writable_target,
    write_csv,
)
from rlinf.history import History
from rlinf.store import RunRecord, RunStore
from rlinf.training import Run, build_world, hyper_of, q_table, train

CONTINUABLE = ("interrupted", "stopped")
"""Statuses a stored run can be continued from."""
TWEAK_FIELDS = {"alpha": ("alpha",), "beta": ("beta",), "epsilon": ("eps_start", "eps_end")}
"""Stored parameter events and the Hyper fields they set (ε: constant from then on)."""
SORT_KEYS = ("created", "label", "env", "algo", "beta", "episodes_done", "status")
TAIL_EPISODES = 100
_MAX_NAME = 200


class LibraryError(ValueError):
    """A request the library cannot carry out (unknown run, bad file, ...); one line."""


def open_store(path: str | os.PathLike | None = None) -> RunStore:
    """The run store at ``path`` ($RLINF_DB or the per-user default), cut-off runs marked."""
    store = RunStore(path or RunStore.default_path())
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


def epsilon_schedule(config: dict) -> str:
    """ε_start→ε_end (−decay/ep), or one number when ε is constant."""
    start, end = config.get("eps_start"), config.get("eps_end", config.get("eps_start"))
    if start is None:
        return ""
    if start == end:
        return f"{start:g}"
    decay = config.get("eps_decay")
    return f"{start:g}→{end:g}" + (f" (−{decay:g}/ep)" if decay else "")


def filter_rows(rows: Sequence[dict], text: str = "", statuses: Sequence[str] = (),
                envs: Sequence[str] = ()) -> list[dict]:  # fmt: skip
    """Rows whose id, label, env or algo contains ``text`` (any case), in these statuses/envs."""
    needle = text.strip().lower()
    return [
        r for r in rows
        if (not statuses or r["status"] in statuses)
        and (not envs or r["env"] in envs)
        and (not needle or any(needle in str(r[k]).lower() for k in ("run_id", "label", "env", "algo")))
    ]  # fmt: skip


def sort_rows(rows: Sequence[dict], key: str = "created", descending: bool = False) -> list[dict]:
    """Rows sorted by one column (missing β last either way)."""
    if key not in SORT_KEYS:
        raise LibraryError(f"cannot sort by {key!r}: choose one of {', '.join(SORT_KEYS)}")
    present = [r for r in rows if r[key] is not None]
    missing = [r for r in rows if r[key] is None]
    return sorted(present, key=lambda r: (r[key], r["run_id"]), reverse=descending) + missing


def list_text(store: RunStore) -> str:
    """The ``runs list`` table."""
    rows = [run_row(r) for r in store.list_runs()]
    if not rows:
        return f"no runs in {store.path}"
    header = ("id", "label", "env", "algo", "beta", "seeds", "episodes", "status", "created")
    lines = [header] + [
        (r["run_id"], r["label"], r["env"], r["algo"], "" if r["beta"] is None else f"{r['beta']:g}",
         str(r["seeds"]), f"{r['episodes_done']}/{r['episodes']}", r["status"],
         r["created"].astimezone().strftime("%Y-%m-%d %H:%M"))
        for r in rows
    ]  # fmt: skip
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip() for line in lines)


def show_text(store: RunStore, run_id: str) -> str:
    """The ``runs show`` report: config, status, events and the recent mean return."""
    record = _record(store, run_id)
    history = load_histories(store, [run_id])[run_id]
    lines = [f"run      {record.run_id}" + (f"  ({record.label})" if record.label else "")]
    lines.append(f"status   {record.status}" + (f": {record.error}" if record.error else ""))
    lines.append(f"episodes {record.episodes_done}/{record.config['episodes']} per seed, "
                 f"{record.config['seeds']} seed(s)")  # fmt: skip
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
    if history.n == 0:
        return None
    return float(history.returns[:, max(0, history.n - n) : history.n].mean())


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
        h = History(len(seeds), n)
        shape = (len(seeds), n)
        h.returns[:, :n] = rows["return"].reshape(shape)
        h.lengths[:, :n] = rows["length"].reshape(shape)
        h.truncated[:, :n] = rows["truncated"].reshape(shape).astype(bool)
        h.entropy[:, :n] = rows["entropy"].reshape(shape)
        for name in ("epsilon", "alpha", "beta", "world_rev"):
            getattr(h, name)[:n] = rows[name][:n]
        h.n = n
        out[run_id] = h
    return out


def load_histories(store: RunStore, run_ids: Sequence[str]) -> dict[str, History]:
    """The stored runs' rows as Histories (empty before a first chunk), for ``curves_figure``."""
    records = {run_id: _record(store, run_id) for run_id in dict.fromkeys(run_ids)}
    found = histories(store.episodes(list(records)))
    return {run_id: found.get(run_id) or History(int(r.config["seeds"]), 1) for run_id, r in records.items()}


# ---------------------------------------------------------------- export
def episodes_csv(store: RunStore, run_ids: Sequence[str]) -> str:
    """The runs' rows in the episodes-CSV contract, runs in the given order."""
    run_ids = _existing(store, run_ids)
    return to_csv_text(EPISODE_COLUMNS, store.episodes(run_ids))


def q_csv(store: RunStore, run_ids: Sequence[str]) -> str:
    """The runs' latest stored Q-tables in the Q-table-CSV contract."""
    tables = []
    for run_id in _existing(store, run_ids):
        record = store.get_run(run_id)
        state = store.load_state(run_id)
        if state is None:
            why = "imported runs carry only episodes" if record.status == "imported" else "no chunk was saved yet"
            raise LibraryError(f"run {run_id!r} has no stored Q-table ({why})")
        config, _ = _world_config(store, record)
        tables.append(q_table(run_id, config, state.q, build_world(config)))
    return to_csv_text(Q_COLUMNS, concat(tables, Q_COLUMNS))


def export_runs(store: RunStore, run_ids: Sequence[str], out: str | os.PathLike,
                q_out: str | os.PathLike | None = None) -> None:  # fmt: skip
    """Write the runs' episodes CSV (and Q-table CSV); both are built before either is written."""
    for target in (out, q_out):
        if target is not None:
            writable_target(target)
    episodes = episodes_csv(store, run_ids)
    q = q_csv(store, run_ids) if q_out is not None else None
    write_csv(out, episodes)
    if q_out is not None:
        write_csv(q_out, q)


# ---------------------------------------------------------------- import
def import_csv(store: RunStore, data: bytes | str | os.PathLike, *,
               max_bytes: int = MAX_IMPORT_BYTES) -> list[str]:  # fmt: skip
    """Import every run of an episodes CSV exported earlier, all or nothing; return their ids.

    Each run's config is rebuilt from its rows (env, algo, seeds, episodes, and α, γ, β, ε of
    its first episode); its status is ``imported``.
    """
    table = read_episodes_csv(data, max_bytes=max_bytes)
    runs = [(run_id, rows, _imported_config(run_id, rows)) for run_id, rows in _split_runs(table)]
    taken = [run_id for run_id, _, _ in runs if _exists(store, run_id)]
    if taken:
        raise LibraryError(
            f"run(s) {', '.join(map(repr, taken))} already in the run store: delete them "
            "first, or change their run_id in the file; nothing was imported"
        )
    done: list[str] = []
    try:
        for run_id, rows, config in runs:
            store.import_rows(run_id, config, rows)
            done.append(run_id)
    except BaseException:
        store.delete(done)
        raise
    return done


def _split_runs(table: dict[str, np.ndarray]) -> list[tuple[str, dict[str, np.ndarray]]]:
    ids = table["run_id"]
    out = []
    for run_id in dict.fromkeys(ids.tolist()):
        rows = {k: v[ids == run_id] for k, v in table.items()}
        order = np.lexsort((rows["episode"], rows["seed"]))
        out.append((run_id, {k: v[order] for k, v in rows.items()}))
    return out


def _imported_config(run_id: str, rows: dict[str, np.ndarray]) -> dict[str, Any]:
    """A run's config rebuilt from its rows; CsvError if the rows do not form one run."""
    _check_name("run_id", run_id)
    config: dict[str, Any] = {}
    for name in ("env", "algo"):
        values = set(rows[name].tolist())
        if len(values) > 1:
            raise CsvError(f"run {run_id}: column {name} has several values ({', '.join(sorted(values))})")
        config[name] = values.pop()
        _check_name(name, config[name])
    if config["algo"] not in ALGOS:
        raise CsvError(f"run {run_id}: unknown algo {config['algo']!r}; expected one of {', '.join(ALGOS)}")
    seeds, counts = np.unique(rows["seed"], return_counts=True)
    if seeds.min() < 0:
        raise CsvError(f"run {run_id}: seed {seeds.min()} is negative")
    for seed, count in zip(seeds.tolist(), counts.tolist()):
        episodes = rows["episode"][rows["seed"] == seed]
        if count != counts[0] or not np.array_equal(episodes, np.arange(count)):
            raise CsvError(
                f"run {run_id}: seed {seed} has episodes {_span(episodes)} but seed {seeds[0]} has "
                f"0..{counts[0] - 1}; every seed needs the same episodes 0..n-1"
            )
    if (rows["length"] < 0).any():
        raise CsvError(f"run {run_id}: column length has a negative value")
    first = {k: v[0].item() for k, v in rows.items() if k in ("alpha", "gamma", "beta", "epsilon")}
    config.update(seeds=int(seeds.size), seed=int(seeds[0]), episodes=int(counts[0]),
                  alpha=first["alpha"], gamma=first["gamma"], eps_start=first["epsilon"],
                  eps_end=rows["epsilon"][int(counts[0]) - 1].item())  # fmt: skip
    if not math.isnan(first["beta"]):
        config["beta"] = first["beta"]
    return config


def _check_name(column: str, value: str) -> None:
    if len(value) > _MAX_NAME or not value.isprintable():
        shown = value[:40].encode("unicode_escape").decode()
        raise CsvError(f"column {column}: {shown!r} is not a plain name of at most {_MAX_NAME} characters")


def _span(episodes: np.ndarray) -> str:
    return f"{episodes.min()}..{episodes.max()} ({episodes.size} rows)"


# ---------------------------------------------------------------- changes
def rename_run(store: RunStore, run_id: str, label: str) -> None:
    """Set a run's label (one line, at most 200 characters)."""
    label = label.strip()
    if len(label) > _MAX_NAME or not label.isprintable():
        raise LibraryError(f"a label must be one line of at most {_MAX_NAME} characters")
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
def train_and_save(config: TrainConfig, store: RunStore, run_id: str, *, label: str = "",
                   on_chunk: Callable[[Run], bool] | None = None) -> Run:  # fmt: skip
    """``training.train`` with each chunk written to the store (one transaction per chunk)."""
    store.create_run(run_id, config.to_dict(), label=label)
    saved = 0

    def save(run: Run) -> bool:
        nonlocal saved
        store.append_chunk(run.run_id, run.episode_table(saved), q=run.state.q,
                           rng=run.state.rng, visits=run.state.visits,
                           episodes_done=run.episodes_done)  # fmt: skip
        saved = run.episodes_done
        return on_chunk(run) if on_chunk is not None else True

    try:
        run = train(config, run_id=run_id, on_chunk=save)
    except KeyboardInterrupt:
        store.set_status(run_id, "stopped")
        raise
    except Exception as exc:
        store.set_status(run_id, "error", f"{type(exc).__name__}: {exc}")
        raise
    store.set_status(run_id, "done" if run.episodes_done >= config.episodes else "stopped")
    return run


def restore_run(store: RunStore, run_id: str) -> Run:
    """Rebuild a stored run as it was after its last saved chunk, to train it further.

    Config, rows, Q/RNG/visit state and the parameter and world changes recorded as events give
    back exactly the Run that was training, so continuing yields the rows it would have made.
    """
    record = _record(store, run_id)
    if record.status not in CONTINUABLE:
        raise LibraryError(
            f"run {run_id!r} is {record.status}: only {' or '.join(CONTINUABLE)} runs can be continued"
        )
    if record.episodes_done >= int(record.config["episodes"]):
        raise LibraryError(f"run {run_id!r} has already trained all its episodes")
    config, edits = _world_config(store, record)
    config.validate()
    state = store.load_state(run_id)
    if state is None:
        return Run.start(config, run_id)
    mdp = build_world(config)
    hyper = hyper_of(config, mdp)
    events = store.events(run_id)
    for event in events:
        fields = TWEAK_FIELDS.get(event["param"], ())
        hyper = replace(hyper, **{f: float(event["value"]) for f in fields})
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
    return Run(config=config, run_id=run_id, mdp=mdp, hyper=hyper, state=agent, history=history,
               world_rev=len(edits), events=events)  # fmt: skip


def _world_config(store: RunStore, record: RunRecord) -> tuple[TrainConfig, list[CellEdit]]:
    """The run's config with the world edits of its events applied, and those edits."""
    try:
        config = TrainConfig.from_dict(record.config)
        edits = [CellEdit(**json.loads(e["value"])) for e in store.events(record.run_id)
                 if e["param"] == "edit"]  # fmt: skip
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
