"""Parquet in and out: the CSV contract's columns, for pandas, polars and DuckDB to read directly.

A file named ``*.parquet`` gets the same columns, in the same order, as the CSV of the same
table: text as strings, integers as int64, floats as float64 with NaN (an empty CSV cell) as
null. It is written batch by batch to a temporary sibling and renamed, like the CSV files.
Reading is as strict as the CSV reader (the file is untrusted input): the episodes columns
with their types, no missing value but β, finite numbers, in batches of bounded size.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rlinf.core.columns import EPISODE_COLUMNS, INTEGER_COLUMNS, NULLABLE_COLUMNS, TEXT_COLUMNS
from rlinf.store.files import BATCH_ROWS, MAX_IMPORT_BYTES, TableFileError, replacing, writable_target

MAGIC = b"PAR1"
"""The first four bytes of every Parquet file."""


def write_parquet(path: str | os.PathLike, columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> None:
    """Write the tables' ``columns``, stacked, as one Parquet file, atomically (TableFileError on failure)."""
    target = writable_target(path)
    try:
        with replacing(target) as handle:
            _write(handle, columns, tables)
    except OSError as exc:
        raise TableFileError(f"cannot write {target}: {exc.strerror or exc}") from None
    except pa.ArrowException as exc:
        raise TableFileError(f"cannot write {target}: {exc}") from None


def parquet_bytes(columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> bytes:
    """The same file as bytes (a download button's data)."""
    sink = io.BytesIO()
    _write(sink, columns, tables)
    return sink.getvalue()


def _write(sink: str | BinaryIO, columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> None:
    """Batch by batch (BATCH_ROWS rows), one schema: the first batch's."""
    writer = None
    for table in tables:
        n = len(table[columns[0]])
        for start in range(0, max(n, 1), BATCH_ROWS):
            batch = _arrow(columns, table, slice(start, start + BATCH_ROWS))
            if writer is None:
                writer = pq.ParquetWriter(sink, batch.schema)
            writer.write_table(batch.cast(writer.schema))
    if writer is None:
        raise TableFileError("no table to write")
    writer.close()


def _arrow(columns: Sequence[str], table: Mapping[str, np.ndarray], rows: slice) -> pa.Table:
    arrays = []
    for name in columns:
        values = np.asarray(table[name])[rows]
        if values.dtype.kind in "OU":
            arrays.append(pa.array(values.astype(object), type=pa.string()))
        elif values.dtype.kind == "f":
            arrays.append(pa.array(values, mask=np.isnan(values), type=pa.float64()))
        else:
            arrays.append(pa.array(values.astype(np.int64) if values.dtype.kind != "b" else values))
    return pa.Table.from_arrays(arrays, names=list(columns))


def parquet_batches(
    data: bytes | str | os.PathLike | BinaryIO,
    *,
    max_bytes: int = MAX_IMPORT_BYTES,
    batch_rows: int = BATCH_ROWS,
    max_rows: tuple[int, str] | None = None,
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """An episodes Parquet file in batches: (row number of the batch's first row, from 1; its
    EPISODE_COLUMNS as the CSV reader gives them). TableFileError names the first problem; with
    ``max_rows`` (limit, message), a footer counting more rows is refused before any is read."""
    source = _source(data, max_bytes)
    try:
        handle = pq.ParquetFile(source)
    except (MemoryError, pa.ArrowMemoryError):
        raise TableFileError(OUT_OF_MEMORY) from None
    except (pa.ArrowException, OSError) as exc:
        raise TableFileError(f"not a readable Parquet file: {exc}") from None
    names = handle.schema_arrow.names
    missing = [c for c in EPISODE_COLUMNS if c not in names]
    if missing:
        expected = ",".join(EPISODE_COLUMNS)
        raise TableFileError(f"missing column(s) {', '.join(missing)}: expected columns {expected}")
    if handle.metadata.num_rows == 0:
        raise TableFileError("the Parquet file has no rows")
    if max_rows is not None and handle.metadata.num_rows > max_rows[0]:
        raise TableFileError(max_rows[1])
    first = 1
    try:  # one thread: a server short of threads fails here as a refusal, not as a bad file
        for batch in handle.iter_batches(batch_size=batch_rows, columns=list(EPISODE_COLUMNS), use_threads=False):
            yield (
                first,
                {name: _column(name, batch.column(name), first) for name in EPISODE_COLUMNS},
            )
            first += batch.num_rows
    except (MemoryError, pa.ArrowMemoryError):
        raise TableFileError(OUT_OF_MEMORY) from None
    except (pa.ArrowException, OSError) as exc:  # a corrupt page is an OSError (thrift)
        if "thread" in str(exc).lower():
            raise TableFileError(OUT_OF_MEMORY) from None
        raise TableFileError(f"not a readable Parquet file: {exc}") from None


OUT_OF_MEMORY = "the server has not the memory (or threads) to read this file now: import it in parts"


def _source(data, max_bytes: int) -> pa.NativeFile | str:
    if isinstance(data, (str, os.PathLike)):
        try:
            size = Path(data).stat().st_size
        except OSError as exc:
            raise TableFileError(f"cannot read {data}: {exc.strerror or exc}") from None
        if size > max_bytes:
            raise TableFileError(f"{data} is larger than the {max_bytes:,}-byte import limit")
        return str(data)
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else data.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise TableFileError(f"the file is larger than the {max_bytes:,}-byte import limit")
    return pa.BufferReader(raw)


def _column(name: str, column: pa.Array, first: int) -> np.ndarray:
    kind = column.type
    if column.null_count and name not in NULLABLE_COLUMNS:
        row = first + column.is_null().to_numpy(zero_copy_only=False).argmax()
        raise TableFileError(f"column {name} has an empty value (row {row})")
    if name in TEXT_COLUMNS:
        if not (pa.types.is_string(kind) or pa.types.is_large_string(kind)):
            raise TableFileError(f"column {name} must be text, not {kind}")
        values = np.array(column.to_pylist(), dtype=object)
        if not all(values):
            raise TableFileError(f"column {name} has an empty value (row {first + list(values).index('')})")
        return values
    if name in INTEGER_COLUMNS:
        if not pa.types.is_integer(kind):
            raise TableFileError(f"column {name} must be integers, not {kind}")
        values = column.to_numpy().astype(np.int64)
        if name == "truncated" and not np.isin(values, (0, 1)).all():
            raise TableFileError("column truncated must be 0 or 1")
        return values
    if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
        raise TableFileError(f"column {name} must be numbers, not {kind}")
    values = column.to_numpy(zero_copy_only=False).astype(np.float64)
    present = ~column.is_null().to_numpy(zero_copy_only=False)
    if not np.isfinite(values[present]).all():
        row = first + int(np.flatnonzero(present & ~np.isfinite(values))[0])
        raise TableFileError(f"column {name}, row {row}: not a finite number")
    values[~present] = np.nan
    return values


def looks_like_parquet(data: bytes | str | os.PathLike | BinaryIO) -> bool:
    """Whether ``data`` starts with Parquet's magic bytes (a seekable stream is rewound)."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data[:4]) == MAGIC
    if isinstance(data, (str, os.PathLike)):
        try:
            with open(data, "rb") as handle:
                return handle.read(4) == MAGIC
        except OSError:
            return False
    if isinstance(data, io.IOBase) or hasattr(data, "seek"):
        start = data.tell()
        head = data.read(4)
        data.seek(start)
        return head == MAGIC
    return False
