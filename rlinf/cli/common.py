"""What every command shares: the usage-error types, the training flags, progress bars, table writers."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator, Sequence

from rlinf.core.config import AS_PRINTED_MAX_STEPS
from rlinf.core.errors import UserError
from rlinf.store.export import (
    write_tables,
)

USAGE_ERRORS = (UserError,)
"""Errors a user's input can cause: reported in one line, exit status 2 (anything else is a bug and
keeps its traceback)."""
TRAIN_FLAGS = (
    "env",
    "algo",
    "episodes",
    "seeds",
    "seed",
    "alpha",
    "gamma",
    "eps_start",
    "eps_end",
    "eps_decay",
    "beta",
    "max_steps",
    "as_printed",
)
"""TrainConfig fields that ``train`` takes as flags (``sweep`` takes all but algo and beta)."""
SWEEP_FLAGS = tuple(f for f in TRAIN_FLAGS if f not in ("algo", "beta"))
AS_PRINTED_HELP = (
    f"q and soft only; the 'no step cap' is a safety cap of {AS_PRINTED_MAX_STEPS:,} steps, warned about if hit"
)
FLAG_NOTES = {
    "max_steps": f"as printed the cap is {AS_PRINTED_MAX_STEPS:,}, warned about if hit",
    "as_printed": AS_PRINTED_HELP,
}
"""What a flag's help adds to its config field's docstring, command-line specifics only."""


def warn_capped(command: str, capped: int, cap: int) -> None:
    """As printed there is no step cap: say so on stderr if the safety cap ever cut an episode."""
    if capped:
        print(
            f"rlinf {command}: warning: {capped} episode(s) hit the step cap of {cap:,} steps and were "
            "cut (truncated = 1); the study's code has no cap",
            file=sys.stderr,
        )


def progress_bar(unit: str):
    """A progress bar on stderr (shown on a terminal only) as an ``on_progress(done, total)``
    (rlinf.core.progress); it closes when done reaches total."""
    from tqdm import tqdm

    bar = tqdm(unit=unit, file=sys.stderr, disable=not sys.stderr.isatty())

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return update


def write_table(path: str, columns: Sequence[str], table: dict) -> None:
    """The table as Parquet when ``path`` ends in .parquet (pyarrow loads only then), else CSV."""
    write_table_stream(path, columns, [table])


def write_table_stream(path: str, columns: Sequence[str], tables: Iterable[dict]) -> None:
    """The tables, stacked, written as they come (one in memory at a time)."""
    write_tables(path, columns, tables)


def seed_blocks(run, rows: int = 50_000) -> Iterator[dict]:
    """The run's episodes-CSV rows a block of seeds at a time (about ``rows`` rows each), in the
    usual seed-major order, so writing 10 M rows never builds them all as text or lists at once."""
    from rlinf.core.training import episode_table

    history, config = run.history, run.config
    step = seeds_per_table(history.n, rows)
    for first in range(0, history.n_seeds, step):
        part = history.view(slice(first, first + step))  # some seeds' rows, no copy
        seeds = config.with_(seed=config.seed + first, seeds=part.returns.shape[0])
        yield episode_table(run.run_id, seeds, run.hyper.gamma, part)


def seeds_per_table(episodes: int, rows: int = 50_000) -> int:
    """Seeds per written table (Parquet: per row group), about ``rows`` rows each."""
    return max(1, rows // max(1, episodes))


def add_ray_flag(parser, what: str) -> None:
    """``--ray [ADDRESS]``: ``what`` trained as Ray tasks (no ADDRESS: a Ray started for the call
    on this machine; ``auto``: the running cluster); the value lands in ``args.ray``."""
    parser.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS", help=what)
