"""A deep study's work cut into cells, one seed block each, run two at a time on this machine's
threads or as Ray tasks (``--ray``): the same cells either way, so the same seeds give the same
numbers. A cell is one compiled program over its block's seeds (seconds to minutes of work), and
a seed's result depends on the block it is vmapped with only through the block's size, which is
the same locally and on Ray."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

WORKERS = 2
"""Cells trained at once locally: a compiled JAX program releases the GIL, and one program of
small networks keeps about one core busy (the machine this was sized on has two)."""
BLOCK_SEEDS = 8
"""Seeds per cell of ``rlinf deep train`` (the studies' cells are their own seed blocks)."""


def run_cells(fn: Callable[[Any], Any], cells: Sequence[Any], ray_address: str | None = None) -> list:
    """``[fn(cell) for cell in cells]``, in order: :data:`WORKERS` threads, or Ray tasks at
    ``ray_address`` (``local``: a Ray started for the call)."""
    if ray_address is None:
        with ThreadPoolExecutor(max_workers=WORKERS) as pool:
            return list(pool.map(fn, cells))
    from rlinf.study.distributed import ray_map

    return ray_map(fn, list(cells), address=ray_address)


def blocks_of(seeds: Sequence[int], size: int = BLOCK_SEEDS) -> list[list[int]]:
    """``seeds`` cut into consecutive blocks of at most ``size``."""
    return [list(seeds[i : i + size]) for i in range(0, len(seeds), size)]
