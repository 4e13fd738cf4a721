"""The run catalog: what the run store holds, as rows, filtered and sorted, as the text of
`runs list` / `runs show`, and as curves (whole, or as bin means for an overlay); renaming and
deleting runs. The ``runs`` CLI and the run library page both read it, so they show runs alike.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from datetime import datetime
from typing import Any

import numpy as np

from rlinf.core import labels
from rlinf.core.config import TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.errors import UserError
from rlinf.core.events import Event, trail
from rlinf.core.history import EPISODE_FIELDS, TAIL_EPISODES, History
from rlinf.core.ids import IdError, check_label
from rlinf.core.labels import ALGO_NAMES
from rlinf.store.runstore import RunRecord, RunStore

OVERLAY_POINTS = 2000
"""Most episodes per seed an overlay reads; longer runs are read as means over bins."""
OVERLAY_ROWS = 200_000
"""Most values (seeds x points) an overlay reads per run: many seeds mean fewer points."""
SORT_KEYS = ("created", "label", "env", "algo", "beta", "episodes_done", "status")


class LibraryError(UserError, ValueError):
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


def _as_changed(row: dict[str, Any], events: Sequence[Event]) -> tuple[str, str]:
    """β and ε as the run has had them: β's values in turn (``1→10``; '' without β), the ε
    schedule followed by the values ε was fixed at (``0.9→0.1 (−0.001/ep), then 0.05``)."""
    beta = "" if row["beta"] is None else labels._trail(trail(events, "beta", [row["beta"]]))
    fixed = trail(events, "epsilon", [])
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
    record = get_record(store, run_id)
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
    lines += [f"  episode {e.episode}: {e.param} = {e.value}" for e in events]
    return "\n".join(lines)


def tail_return(history: History, n: int = TAIL_EPISODES) -> float | None:
    """Mean return over seeds of the last ``n`` episodes; None before the first episode."""
    return float(history.tail_mean(n).mean()) if history.n else None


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
    records = {run_id: get_record(store, run_id) for run_id in dict.fromkeys(run_ids)}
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
    record = get_record(store, run_id)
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


def rename_run(store: RunStore, run_id: str, label: str) -> None:
    """Set a run's label (one printable line, at most 200 characters)."""
    try:
        label = check_label(label)
    except IdError as exc:
        raise LibraryError(str(exc)) from None
    get_record(store, run_id)
    store.rename(run_id, label)


def delete_runs(store: RunStore, run_ids: Sequence[str]) -> int:
    """Delete runs with all their rows; refuses (deleting nothing) unknown or training runs."""
    records = [get_record(store, run_id) for run_id in dict.fromkeys(run_ids)]
    busy = [r.run_id for r in records if r.status in ("running", "paused")]
    if busy:
        raise LibraryError(f"run(s) {', '.join(map(repr, busy))} are still training: stop them first")
    return store.delete([r.run_id for r in records])


def current_config(store: RunStore, run_id: str) -> TrainConfig:
    """The config of a stored run with every grid edit it has seen: the config of the model it trains on now."""
    return edited_config(store, get_record(store, run_id))[0]


def edited_config(store: RunStore, record: RunRecord) -> tuple[TrainConfig, list[CellEdit]]:
    """The run's config with the world edits of its events applied, and those edits."""
    try:
        config = TrainConfig.from_dict(record.config)
        edits = [e.cell_edit() for e in store.events(record.run_id) if e.is_edit]
    except (TypeError, ValueError) as exc:
        raise LibraryError(f"run {record.run_id!r}: its stored config or world edits are damaged ({exc})") from None
    return config.with_(edits=config.edits + tuple(edits)), edits


def get_record(store: RunStore, run_id: str) -> RunRecord:
    """The stored run ``run_id``, or LibraryError naming the store it is not in."""
    try:
        return store.get_run(run_id)
    except KeyError:
        raise LibraryError(f"no run {run_id!r} in the run store {store.path}") from None


def existing_ids(store: RunStore, run_ids: Sequence[str]) -> list[str]:
    """``run_ids`` once each, in order; LibraryError if none is given or one is not stored."""
    run_ids = list(dict.fromkeys(run_ids))
    if not run_ids:
        raise LibraryError("no runs given")
    for run_id in run_ids:
        get_record(store, run_id)
    return run_ids


def _stamp(moment: datetime) -> str:
    return moment.astimezone().strftime("%Y-%m-%d %H:%M:%S")
