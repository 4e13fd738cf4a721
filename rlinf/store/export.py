"""CSV in and out. The column lists here are a public contract: keep them stable.

Episodes CSV: one row per (seed, episode), columns EPISODE_COLUMNS. Q-table CSV: one row per
(seed, state, action), columns Q_COLUMNS. Files are written to a temporary sibling and renamed,
so a failure never leaves a half-written file; large tables are written batch by batch. Text
cells a spreadsheet would run as a formula are written with a leading ``'`` (numbers never).
Reading is strict and streaming: the file is untrusted input, parsed in bounded memory.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np

from rlinf.core.columns import EPISODE_COLUMNS, INTEGER_COLUMNS, Q_COLUMNS, TEXT_COLUMNS  # noqa: F401  (Q_COLUMNS re-exported)
from rlinf.store.csvtext import csv_rows
from rlinf.store.files import BATCH_ROWS, MAX_IMPORT_BYTES, TableFileError, replacing, writable_target

MAX_LINE_BYTES = 4096
"""Longest line an import accepts (an exported row is about 120 bytes): bounds every field and
every row, so a crafted file cannot make one row take gigabytes."""
_BLOCK_BYTES = 1 << 16
_FORMULA_START = ("=", "+", "@", "\t", "\r", "-")
"""A spreadsheet runs a cell starting with one of these as a formula (``-`` unless a number)."""


def neutral_text(text: str) -> str:
    """``text`` as a spreadsheet shows it, never runs it: a leading ``'`` before ``= + @``, a tab,
    a carriage return, or a ``-`` that does not start a number (``-13.0`` stays as it is)."""
    if text.startswith(_FORMULA_START) and not (text[0] == "-" and _is_number(text)):
        return "'" + text
    return text


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_chunks(columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> Iterator[str]:
    """The header, then the tables' rows as CSV text, formatted column by column (floats in
    shortest round-trip form, NaN empty, text through :func:`neutral_text`): one chunk per
    BATCH_ROWS rows, so a caller that writes chunks as they come holds one batch's text."""
    yield ",".join(columns) + "\n"
    for table in tables:
        n = len(table[columns[0]]) if columns else 0
        for start in range(0, n, BATCH_ROWS):
            batch = {c: np.asarray(table[c])[start : start + BATCH_ROWS] for c in columns}
            yield csv_rows(columns, batch, neutral_text)


def to_csv_text(columns: Sequence[str], table: Mapping[str, np.ndarray]) -> str:
    """Render a column table as CSV text (floats in shortest round-trip form, NaN empty)."""
    return "".join(csv_chunks(columns, [table]))


def write_csv(path: str | os.PathLike, text: str | Iterable[str]) -> None:
    """Write ``text`` (or its chunks, as they come) atomically: to a new sibling, then renamed
    over ``path``."""
    target = writable_target(path)
    try:
        with replacing(target) as handle:
            for chunk in [text] if isinstance(text, str) else text:
                handle.write(chunk.encode("utf-8"))
    except UnicodeEncodeError as exc:
        raise TableFileError(f"cannot write {target}: the text is not valid Unicode ({exc.reason})") from None
    except OSError as exc:
        raise TableFileError(f"cannot write {target}: {exc.strerror or exc}") from None


def write_tables(path: str | os.PathLike, columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> None:
    """The tables, stacked, as Parquet when ``path`` ends in .parquet (pyarrow loads only then),
    else as CSV text; written as they come (one in memory at a time), atomically."""
    if str(path).lower().endswith(".parquet"):
        from rlinf.store.parquet import write_parquet

        write_parquet(path, columns, tables)
    else:
        write_csv(path, csv_chunks(columns, tables))


def concat(tables: Iterable[Mapping[str, np.ndarray]], columns: Sequence[str]) -> dict:
    """Stack several column tables (e.g. several runs) into one."""
    tables = list(tables)
    if not tables:
        return {c: np.zeros(0) for c in columns}
    return {c: np.concatenate([np.asarray(t[c]) for t in tables]) for c in columns}


def read_episodes_csv(data: bytes | str | os.PathLike | BinaryIO, *, max_bytes: int = MAX_IMPORT_BYTES) -> dict:
    """Parse and validate a whole episodes CSV exported earlier; raise TableFileError naming the problem.

    For files of any size use :func:`episode_batches`, which this stacks.
    """
    batches = [table for _, table in episode_batches(data, max_bytes=max_bytes)]
    table = concat(batches, EPISODE_COLUMNS)
    _check_unique(table)
    return table


def episode_batches(
    data: bytes | str | os.PathLike | BinaryIO,
    *,
    max_bytes: int = MAX_IMPORT_BYTES,
    batch_rows: int = BATCH_ROWS,
    max_rows: tuple[int, str] | None = None,
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Parse an episodes CSV in batches: (line number of the batch's first row, its columns).

    Nothing is evaluated: every cell is parsed as int, float or plain text. Memory is bounded by
    ``batch_rows`` and MAX_LINE_BYTES whatever the file holds; a bad cell raises TableFileError naming
    its line. Uniqueness and per-run shape are the caller's to check (they span batches).
    A Parquet file (rlinf.store.parquet, loaded only then) gives the same batches; with
    ``max_rows`` (limit, message) one whose footer counts more rows is refused before any is read
    (a CSV's rows are counted by the caller as they come).
    """
    from rlinf.store.parquet import looks_like_parquet, parquet_batches

    if looks_like_parquet(data):
        yield from parquet_batches(data, max_bytes=max_bytes, batch_rows=batch_rows, max_rows=max_rows)
        return
    lines = _lines(data, max_bytes)
    pending = [False]

    def one_line_rows() -> Iterator[str]:
        for number, line in lines:
            if pending[0]:
                raise TableFileError(f"not an episodes CSV: row {number - 1} has a quoted field that spans lines")
            pending[0] = True
            yield line

    reader = csv.reader(one_line_rows())
    try:
        header = next(reader, None)
        if header is None:
            raise TableFileError("the CSV is empty: expected a header row")
        pending[0] = False
        expected = list(EPISODE_COLUMNS)
        missing = [c for c in expected if c not in header]
        if missing:
            raise TableFileError(f"missing column(s) {', '.join(missing)}: expected header {','.join(expected)}")
        if header[: len(expected)] != expected:
            raise TableFileError(f"wrong header: expected it to start with {','.join(expected)}")
        cells: list[list[str]] = [[] for _ in expected]
        first, number = 2, 1
        for row in reader:
            pending[0] = False
            number += 1
            if len(row) != len(header):
                raise TableFileError(f"row {number} has {len(row)} fields, the header has {len(header)}")
            for column, cell in zip(cells, row):
                column.append(cell)
            if len(cells[0]) >= batch_rows:
                yield first, _parse_batch(cells, first)
                cells, first = [[] for _ in expected], number + 1
    except csv.Error as exc:
        raise TableFileError(f"not a readable CSV file: {exc}") from None
    if number == 1:
        raise TableFileError("the CSV has a header but no rows")
    if cells[0]:
        yield first, _parse_batch(cells, first)


def _parse_batch(cells: list[list[str]], first: int) -> dict[str, np.ndarray]:
    return {name: _parse_column(name, column, first) for name, column in zip(EPISODE_COLUMNS, cells)}


def _lines(data, max_bytes: int) -> Iterator[tuple[int, str]]:
    """(line number, text) of each line, read in blocks; refuses binary, non-UTF-8 and over-long
    input and anything beyond ``max_bytes`` (checked up front when the size is known)."""
    handle, size, name = _open(data)
    if size is not None and size > max_bytes:
        raise TableFileError(f"{name} is {_size(size)}: imports are limited to {_size(max_bytes)}")
    total, number, buffer, too_long = 0, 0, b"", False
    with handle if isinstance(data, (str, os.PathLike)) else contextlib.nullcontext():
        while True:
            try:
                block = handle.read(_BLOCK_BYTES)
            except OSError as exc:
                raise TableFileError(f"cannot read {name}: {exc.strerror or exc}") from None
            total += len(block)
            if total > max_bytes:
                raise TableFileError(f"{name} is over {_size(max_bytes)}: imports are limited to {_size(max_bytes)}")
            if b"\x00" in block:
                raise TableFileError("not a CSV file: it contains binary data")
            if too_long:  # drain the over-long line (still looking for binary data), then refuse
                if b"\n" in block or not block:
                    raise TableFileError(
                        f"not an episodes CSV: line {number + 1} is longer than {MAX_LINE_BYTES} bytes"
                    )
                continue
            buffer += block
            *complete, buffer = buffer.split(b"\n")
            for raw in complete:
                number += 1
                yield number, _decode(raw, number) + "\n"
            if len(buffer) > MAX_LINE_BYTES:
                too_long, buffer = True, b""
                continue
            if not block:
                if buffer:
                    number += 1
                    yield number, _decode(buffer, number)
                return


def _decode(raw: bytes, number: int) -> str:
    if len(raw) > MAX_LINE_BYTES:
        raise TableFileError(f"not an episodes CSV: line {number} is longer than {MAX_LINE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise TableFileError("not a CSV file: it is not UTF-8 text") from None
    return text.removeprefix("\ufeff") if number == 1 else text


def _open(data) -> tuple[BinaryIO, int | None, str]:
    """A binary stream of ``data`` (bytes, a path, or an open binary file), its size if known."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return io.BytesIO(data), len(data), "the file"
    if hasattr(data, "read"):
        size = getattr(data, "size", None)
        return data, size if isinstance(size, int) else None, "the file"
    path = Path(data)
    try:
        size = path.stat().st_size
        handle = path.open("rb")
    except OSError as exc:
        raise TableFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    return handle, size, str(path)


def _size(n_bytes: int) -> str:
    """A byte count for a message: 512 bytes, 3.0 KiB, 256.0 MiB."""
    if n_bytes < 1024:
        return f"{n_bytes} bytes"
    if n_bytes < 2**20:
        return f"{n_bytes / 1024:.1f} KiB"
    return f"{n_bytes / 2**20:.1f} MiB"


def _parse_column(name: str, cells: list[str], first: int) -> np.ndarray:
    if name in TEXT_COLUMNS:
        if not all(cells):
            raise TableFileError(f"column {name} has an empty value (row {cells.index('') + first})")
        return np.array(cells, dtype=object)
    if name == "beta":
        return np.array([_to_float(name, c, i + first) if c else math.nan for i, c in enumerate(cells)])
    if name in INTEGER_COLUMNS:
        out = np.array([_to_int(name, c, i + first) for i, c in enumerate(cells)], dtype=np.int64)
        if name == "truncated" and not np.isin(out, (0, 1)).all():
            raise TableFileError("column truncated must be 0 or 1")
        return out
    return np.array([_to_float(name, c, i + first) for i, c in enumerate(cells)])


def _to_int(name: str, cell: str, row: int) -> int:
    try:
        value = int(cell)
    except ValueError:
        raise TableFileError(f"column {name}, row {row}: {_shown(cell)} is not an integer") from None
    if not -(2**63) <= value < 2**63:
        raise TableFileError(f"column {name}, row {row}: {_shown(cell)} is beyond the 64-bit integer range")
    return value


def _to_float(name: str, cell: str, row: int) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise TableFileError(f"column {name}, row {row}: {_shown(cell)} is not a number") from None
    if not math.isfinite(value):
        raise TableFileError(f"column {name}, row {row}: {_shown(cell)} is not a finite number")
    return value


def _shown(cell: str) -> str:
    return repr(cell) if len(cell) <= 40 else repr(cell[:40]) + "…"


def _check_unique(table: dict) -> None:
    keys = list(zip(table["run_id"].tolist(), table["seed"].tolist(), table["episode"].tolist()))
    if len(set(keys)) != len(keys):
        seen = set()
        for i, key in enumerate(keys):
            if key in seen:
                raise TableFileError(f"duplicate row {i + 2}: run {key[0]}, seed {key[1]}, episode {key[2]}")
            seen.add(key)
