"""Crafted input files for the import limits, shared by the tests and bench.memory: a small file
that holds many rows (a file's size bounds nothing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rlinf.store.export import EPISODE_COLUMNS


def row_heavy_parquet(path: Path, seeds: int = 3, episodes: int = 1_000_000, run_id: str = "rows") -> None:
    """A valid episodes Parquet file of ``seeds`` x ``episodes`` rows, every row within training's
    bounds, in about a megabyte per 3 M rows (dictionaries, delta encoding and zstd)."""
    n = seeds * episodes
    columns = {
        "run_id": pa.array([run_id] * n),
        "env": pa.array(["CliffWalking-v1"] * n),
        "algo": pa.array(["q"] * n),
        "seed": np.repeat(np.arange(seeds, dtype=np.int64), episodes),
        "episode": np.tile(np.arange(episodes, dtype=np.int64), seeds),
        "return": np.full(n, -13.0),
        "length": np.full(n, 13, dtype=np.int64),
        "truncated": np.zeros(n, dtype=np.int64),
        "epsilon": np.full(n, 0.1),
        "beta": pa.nulls(n, pa.float64()),
        "alpha": np.full(n, 0.8),
        "gamma": np.full(n, 0.95),
        "entropy": np.zeros(n),
        "world_rev": np.zeros(n, dtype=np.int64),
    }
    table = pa.table({c: columns[c] for c in EPISODE_COLUMNS})
    deltas = {"seed": "DELTA_BINARY_PACKED", "episode": "DELTA_BINARY_PACKED"}
    pq.write_table(table, path, compression="zstd", use_dictionary=["run_id", "env", "algo"], column_encoding=deltas)
