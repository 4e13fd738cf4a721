"""CSV in and out. The column lists here are a public contract: keep them stable.

Episodes CSV: one row per (seed, episode), columns EPISODE_COLUMNS. Q-table CSV: one row per
(seed, state, action), columns Q_COLUMNS. Files are written to a temporary sibling and renamed,
so a failure never leaves a half-written file. Reading is strict: the file is untrusted input.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

EPISODE_COLUMNS = (
    "run_id", "env", "algo", "seed", "episode", "return", "length", "truncated",
    "epsilon", "beta", "alpha", "gamma", "entropy", "world_rev",
)  # fmt: skip
"""``return`` is the undiscounted sum of the env's rewards; ``beta`` is empty without one;
``entropy`` is the mean entropy (nats) of the policy without exploration along the episode;
``world_rev`` counts the world edits in force (0 = the env as registered)."""
Q_COLUMNS = ("run_id", "seed", "state", "row", "col", "action", "q", "pi")
"""``q`` as learned (soft: the study's β-scaled units); ``pi`` the policy without exploration."""

_INT_COLUMNS = ("seed", "episode", "length", "truncated", "world_rev")
_FLOAT_COLUMNS = ("return", "epsilon", "alpha", "gamma", "entropy")
_STR_COLUMNS = ("run_id", "env", "algo")
MAX_IMPORT_BYTES = 256 * 1024 * 1024
"""Refuse imports larger than this (about 2.5 million rows)."""
_UMASK = os.umask(0o022)
os.umask(_UMASK)
"""The process umask, read once at import: written files get the usual mode, not mkstemp's 0600."""


class CsvError(ValueError):
    """A CSV that cannot be read or written; the message is one line naming the problem."""


def writable_target(path: str | os.PathLike) -> Path:
    """Check up front that ``path`` can be written, so no training is wasted on a bad path."""
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise CsvError(f"cannot write {target}: it is a directory")
    if not parent.is_dir():
        raise CsvError(f"cannot write {target}: directory {parent} does not exist")
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".rlinf-probe-"):
            pass
    except OSError as exc:
        raise CsvError(f"cannot write {target}: {exc.strerror or exc}") from None
    return target


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def to_csv_text(columns: Sequence[str], table: Mapping[str, np.ndarray]) -> str:
    """Render a column table as CSV text (floats in shortest round-trip form, NaN empty)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    lists = [np.asarray(table[c]).tolist() for c in columns]
    writer.writerows([_cell(v) for v in row] for row in zip(*lists))
    return buffer.getvalue()


def write_csv(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` atomically: to a temporary sibling, then rename over ``path``."""
    target = writable_target(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent if str(target.parent) else ".", prefix=".rlinf-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, target)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, UnicodeEncodeError):
            raise CsvError(f"cannot write {target}: the text is not valid Unicode ({exc.reason})") from None
        if isinstance(exc, OSError):
            raise CsvError(f"cannot write {target}: {exc.strerror or exc}") from None
        raise


def concat(tables: Iterable[Mapping[str, np.ndarray]], columns: Sequence[str]) -> dict:
    """Stack several column tables (e.g. several runs) into one."""
    tables = list(tables)
    if not tables:
        return {c: np.zeros(0) for c in columns}
    return {c: np.concatenate([np.asarray(t[c]) for t in tables]) for c in columns}


def read_episodes_csv(data: bytes | str | os.PathLike, *, max_bytes: int = MAX_IMPORT_BYTES) -> dict:
    """Parse and validate an episodes CSV exported earlier; raise CsvError naming the problem.

    Nothing is evaluated: every cell is parsed as int, float or plain text.
    """
    raw = _read_bytes(data, max_bytes)
    if b"\x00" in raw:
        raise CsvError("not a CSV file: it contains binary data")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CsvError("not a CSV file: it is not UTF-8 text") from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise CsvError(f"not a readable CSV file: {exc}") from None
    header = rows.pop(0) if rows else None
    if header is None:
        raise CsvError("the CSV is empty: expected a header row")
    expected = list(EPISODE_COLUMNS)
    missing = [c for c in expected if c not in header]
    if missing:
        raise CsvError(f"missing column(s) {', '.join(missing)}: expected header {','.join(expected)}")
    if header[: len(expected)] != expected:
        raise CsvError(f"wrong header: expected it to start with {','.join(expected)}")
    if not rows:
        raise CsvError("the CSV has a header but no rows")
    table = {}
    for j, name in enumerate(expected):
        cells = []
        for i, row in enumerate(rows):
            if len(row) != len(header):
                raise CsvError(f"row {i + 2} has {len(row)} fields, the header has {len(header)}")
            cells.append(row[j])
        table[name] = _parse_column(name, cells)
    _check_unique(table)
    return table


def _read_bytes(data, max_bytes: int) -> bytes:
    if isinstance(data, bytes):
        raw = data
    else:
        path = Path(data)
        try:
            size = path.stat().st_size
        except OSError as exc:
            raise CsvError(f"cannot read {path}: {exc.strerror or exc}") from None
        if size > max_bytes:
            raise CsvError(f"{path} is {_size(size)}: imports are limited to {_size(max_bytes)}")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise CsvError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(raw) > max_bytes:
        raise CsvError(f"the file is {_size(len(raw))}: imports are limited to {_size(max_bytes)}")
    return raw


def _size(n_bytes: int) -> str:
    """A byte count for a message: 512 bytes, 3.0 KiB, 256.0 MiB."""
    if n_bytes < 1024:
        return f"{n_bytes} bytes"
    if n_bytes < 2**20:
        return f"{n_bytes / 1024:.1f} KiB"
    return f"{n_bytes / 2**20:.1f} MiB"


def _parse_column(name: str, cells: list[str]) -> np.ndarray:
    if name in _STR_COLUMNS:
        if any(not c for c in cells):
            raise CsvError(f"column {name} has an empty value (row {cells.index('') + 2})")
        return np.array(cells, dtype=object)
    if name == "beta":
        return np.array([_to_float(name, c, i) if c else math.nan for i, c in enumerate(cells)])
    if name in _INT_COLUMNS:
        out = np.array([_to_int(name, c, i) for i, c in enumerate(cells)], dtype=np.int64)
        if name == "truncated" and not np.isin(out, (0, 1)).all():
            raise CsvError("column truncated must be 0 or 1")
        return out
    return np.array([_to_float(name, c, i) for i, c in enumerate(cells)])


def _to_int(name: str, cell: str, i: int) -> int:
    try:
        return int(cell)
    except ValueError:
        raise CsvError(f"column {name}, row {i + 2}: {cell!r} is not an integer") from None


def _to_float(name: str, cell: str, i: int) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise CsvError(f"column {name}, row {i + 2}: {cell!r} is not a number") from None
    if not math.isfinite(value):
        raise CsvError(f"column {name}, row {i + 2}: {cell!r} is not a finite number")
    return value


def _check_unique(table: dict) -> None:
    keys = list(zip(table["run_id"].tolist(), table["seed"].tolist(), table["episode"].tolist()))
    if len(set(keys)) != len(keys):
        seen = set()
        for i, key in enumerate(keys):
            if key in seen:
                raise CsvError(f"duplicate row {i + 2}: run {key[0]}, seed {key[1]}, episode {key[2]}")
            seen.add(key)
