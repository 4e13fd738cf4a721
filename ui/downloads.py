"""Every page's download buttons: one row cap (``rlinf.store.downloads.MAX_ROWS``), stated on each
button, and files built only when clicked, a batch of rows at a time into a temporary file.

A button over the cap is disabled; Streamlit then drops its callable on the server, so a crafted
client's click builds nothing. The callable counts the rows again when it runs (a live run grows
between the page run and the click) and refuses to build more than the cap.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, BinaryIO

import numpy as np

from rlinf.live import LiveRun
from rlinf.store import downloads as files
from rlinf.store import transfer
from rlinf.store.downloads import cap_text, check_rows, csv_file, episode_blocks, parquet_file, table_rows
from rlinf.store.export import EPISODE_COLUMNS, Q_COLUMNS
from rlinf.store.runstore import RunStore

CSV = "text/csv"
PARQUET = "application/vnd.apache.parquet"


def button(
    where: Any,
    label: str,
    build: Callable[[], BinaryIO],
    *,
    rows: int | None,
    file_name: str,
    key: str,
    mime: str = CSV,
    disabled: bool = False,
    why: str | None = None,
) -> None:
    """A download of ``rows`` rows (None: counted by ``build``) built by ``build`` on click
    (``where``: st or a column); ``disabled`` with ``why`` for a reason other than the cap."""
    too_big = rows is not None and rows > files.MAX_ROWS
    where.download_button(
        label,
        data=build,
        file_name=file_name,
        mime=mime,
        key=key,
        on_click="ignore",
        disabled=too_big or disabled,
        help=(f"{why}. " if why and disabled else "") + cap_text(rows),
    )


def table_csv(columns: Sequence[str], make_table: Callable[[], Mapping[str, np.ndarray]]) -> Callable[[], BinaryIO]:
    """A build callable: the table made on click (not on every page run), checked against the
    cap, written as CSV."""

    def build() -> BinaryIO:
        table = make_table()
        check_rows(table_rows(table))
        return csv_file(columns, [table])

    return build


def stored_episodes(
    store: RunStore, run_ids: Sequence[str], rows: int, writer: Callable = csv_file
) -> Callable[[], BinaryIO]:
    """A build callable: stored runs' episodes read from the store a batch at a time."""

    def build() -> BinaryIO:
        check_rows(rows)
        return writer(EPISODE_COLUMNS, transfer.episode_tables(store, run_ids))

    return build


def live_rows(lives: Iterable[LiveRun]) -> int:
    """Episode rows of these live runs now (seeds x episodes done)."""
    return sum(snap.history.n_seeds * snap.episodes_done for snap in (r.snapshot() for r in lives))


def live_episodes(lives: Sequence[LiveRun], writer: Callable = csv_file) -> Callable[[], BinaryIO]:
    """A build callable: the live runs' episodes as they are at the click, a block of seeds at a time."""

    def build() -> BinaryIO:
        snaps = [r.snapshot() for r in lives]
        check_rows(sum(s.history.n_seeds * s.episodes_done for s in snaps))
        blocks = (b for s in snaps for b in episode_blocks(s.run_id, s.config, s.hyper.gamma, s.history))
        return writer(EPISODE_COLUMNS, blocks)

    return build


def live_exports(where: Any, lives: Sequence[LiveRun], stem: str) -> None:
    """The Train page's three downloads of the chosen live runs (files named ``stem-...``):
    episodes CSV, Q-table CSV, episodes Parquet."""
    rows = live_rows(lives)
    q_rows = sum(r.snapshot().q.size for r in lives)
    common = {"disabled": not lives, "why": "Pick at least one run"}
    c1, c2, c3 = where.columns(3)
    button(
        c1, "Download episodes CSV", live_episodes(lives), rows=rows, file_name=f"{stem}-episodes.csv",
        key="dl-episodes", **common,
    )  # fmt: skip
    button(
        c2, "Download Q-table CSV", live_q_tables(lives), rows=q_rows, file_name=f"{stem}-qtable.csv",
        key="dl-q", **common,
    )  # fmt: skip
    button(
        c3,
        "Download episodes Parquet",
        live_episodes(lives, parquet_file),
        rows=rows,
        file_name=f"{stem}-episodes.parquet",
        mime=PARQUET,
        key="dl-episodes-parquet",
        **common,
    )


def live_q_tables(lives: Sequence[LiveRun]) -> Callable[[], BinaryIO]:
    """A build callable: the live runs' latest Q-tables at the click, as one CSV."""

    def build() -> BinaryIO:
        tables = [r.snapshot().q_table() for r in lives]
        check_rows(sum(table_rows(t) for t in tables))
        return csv_file(Q_COLUMNS, tables)

    return build
