"""What every table file shares, CSV or Parquet: the error type, the import limits, the batch
size, and the atomic write (a new sibling file, renamed over the target when whole)."""

from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from rlinf.core.errors import UserError

MAX_IMPORT_BYTES = 256 * 1024 * 1024
"""Refuse imports larger than this (about 2.5 million rows)."""
BATCH_ROWS = 50_000
"""Rows parsed (and written) at a time: memory stays bounded whatever the file's size."""


class TableFileError(UserError, ValueError):
    """A table file (CSV or Parquet) that cannot be read or written; the message is one line
    naming the problem."""


def writable_target(path: str | os.PathLike) -> Path:
    """Check up front that ``path`` can be written, so no training is wasted on a bad path."""
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise TableFileError(f"cannot write {target}: it is a directory")
    if not parent.is_dir():
        raise TableFileError(f"cannot write {target}: directory {parent} does not exist")
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".rlinf-probe-"):
            pass
    except OSError as exc:
        raise TableFileError(f"cannot write {target}: {exc.strerror or exc}") from None
    return target


@contextlib.contextmanager
def replacing(target: Path) -> Iterator[BinaryIO]:
    """A new file beside ``target``, open for writing; renamed over ``target`` when the block ends,
    removed if it fails. Created with mode 0o666 as ``open()`` does, so the kernel applies the
    process umask (never read or changed here: flipping it would race other threads)."""
    tmp = target.with_name(f".rlinf-{secrets.token_hex(8)}-{target.name}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as handle:
            yield handle
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
