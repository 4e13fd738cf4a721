"""Files a page offers as downloads: one row cap for every page, built on click into a temp file.

A download is served from the server's memory (Streamlit keeps the file's bytes until the
session lets go of it), so every download on every page is held to :data:`MAX_ROWS` rows,
counted before anything is built and again when it is built (a live run grows in between). The
file is written a batch of rows at a time into a temporary file, which is then handed over:
the rows are never one giant string or one giant table in memory.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import BinaryIO

import numpy as np

from rlinf.core import settings
from rlinf.core.config import TrainConfig
from rlinf.core.errors import UserError
from rlinf.core.history import History
from rlinf.core.training import episode_table
from rlinf.store.export import csv_chunks

MAX_ROWS = settings.later(settings.whole, "RLINF_MAX_DOWNLOAD_ROWS", 2_000_000)
"""Most rows any download on any page may hold (RLINF_MAX_DOWNLOAD_ROWS): about 110 bytes a
row stay in the server's memory while the download is offered; the CLI exports any size."""
BLOCK_ROWS = 50_000
"""Rows built and written at a time."""


class DownloadTooLarge(UserError, ValueError):
    """A download over :data:`MAX_ROWS` rows; the message is one line saying what to do instead."""


def cap_text(rows: int | None = None) -> str:
    """The ceiling as a page states it, for a download of ``rows`` rows (None: not counted yet)."""
    text = f"every download is limited to {MAX_ROWS:,} rows (RLINF_MAX_DOWNLOAD_ROWS)"
    if rows is None:
        return text[0].upper() + text[1:]
    text = f"{rows:,} rows; {text}"
    if rows > MAX_ROWS:
        text += ": on the server, `python -m rlinf runs export ID ... --out FILE` writes any size"
    return text


def check_rows(rows: int) -> int:
    """``rows`` if a download may hold that many, else DownloadTooLarge."""
    if rows > MAX_ROWS:
        raise DownloadTooLarge(cap_text(rows))
    return rows


def spooled(chunks: Iterable[str | bytes]) -> BinaryIO:
    """The chunks written one by one to a temporary file, returned open for reading from the
    start (the name is unlinked at once: the file goes when the reader is closed or collected)."""
    fd, path = tempfile.mkstemp(prefix="rlinf-download-")
    try:
        with os.fdopen(fd, "wb") as out:
            for chunk in chunks:
                out.write(chunk.encode() if isinstance(chunk, str) else chunk)
        return open(path, "rb")
    finally:
        os.unlink(path)


def csv_file(columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> BinaryIO:
    """The tables as one CSV, written a batch at a time into a temporary file."""
    return spooled(csv_chunks(columns, tables))


def parquet_file(columns: Sequence[str], tables: Iterable[Mapping[str, np.ndarray]]) -> BinaryIO:
    """The tables as one Parquet file, written a batch at a time into a temporary file."""
    from rlinf.store.parquet import write_parquet

    fd, path = tempfile.mkstemp(prefix="rlinf-download-", suffix=".parquet")
    os.close(fd)
    try:
        write_parquet(path, columns, tables)
        return open(path, "rb")
    finally:
        os.unlink(path)


def episode_blocks(
    run_id: str, config: TrainConfig, gamma: float, history: History, rows: int = BLOCK_ROWS
) -> Iterator[dict[str, np.ndarray]]:
    """A run's episodes-CSV rows a block of seeds at a time (about ``rows`` rows each), in the
    usual seed-major order, so a big run is never built as one table."""
    step = max(1, rows // max(1, history.n))
    for first in range(0, history.n_seeds, step):
        part = history.view(slice(first, first + step))  # some seeds' rows, no copy
        seeds = config.with_(seed=config.seed + first, seeds=part.returns.shape[0])
        yield episode_table(run_id, seeds, gamma, part)


def table_rows(table: Mapping[str, np.ndarray]) -> int:
    """How many rows a table of columns holds."""
    return len(next(iter(table.values()))) if table else 0
