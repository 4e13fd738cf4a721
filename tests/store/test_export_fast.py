"""The column-wise CSV writer against csv.writer cell by cell (the reference is written here),
and Parquet files with the same columns: written by the CLI, read by pyarrow and pandas, imported
into the run store and exported back as the same CSV bytes; strict about bad files."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rlinf.cli import main
from rlinf.core.config import TrainConfig
from rlinf.core.training import train
from rlinf.store import transfer
from rlinf.store.csvtext import csv_rows
from rlinf.store.export import BATCH_ROWS, EPISODE_COLUMNS, Q_COLUMNS, to_csv_text
from rlinf.store.runstore import RunStore


def reference_csv(columns, table, text=lambda s: s) -> str:
    """What export wrote before: csv.writer, one Python call per cell."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for row in zip(*(np.asarray(table[c]).tolist() for c in columns)):
        cells = []
        for v in row:
            if isinstance(v, float):
                cells.append("" if math.isnan(v) else repr(v))
            else:
                cells.append(text(v) if isinstance(v, str) else str(v))
        writer.writerow(cells)
    return buffer.getvalue()


def test_tricky_cells_match_csv_writer():
    rng = np.random.default_rng(3)
    alphabet = ["a", ",", '"', "\n", "\r", " ", "\t", "=", "é", "-", "1"]
    n = 3000  # above the size where repeated values are formatted once
    table = {
        "text": np.array(["".join(rng.choice(alphabet, rng.integers(0, 5))) for _ in range(n)], dtype=object),
        "few": np.array(rng.choice(["q", "soft", "x,y", 'say "hi"'], n), dtype=object),
        "float": rng.choice([0.1, -0.0, 0.0, 1e300, math.nan, math.inf, -math.inf, 1 / 3, 5e-324], n),
        "dense": rng.normal(size=n),
        "repeats": np.tile([0.9, 0.899, math.nan, -0.0], n // 4),
        "int": rng.integers(-(2**62), 2**62, n),
        "small": rng.integers(0, 3, n),
        "bool": rng.integers(0, 2, n).astype(bool),
        "nan": np.full(n, math.nan),
        "mixed": np.array([["x,1", 2.5, math.nan, 7, True][i % 5] for i in range(n)], dtype=object),
    }
    columns = list(table)
    assert csv_rows(columns, table) == reference_csv(columns, table)
    for column in columns:  # one column alone: csv.writer quotes a lone empty field
        assert csv_rows([column], table) == reference_csv([column], table), column


def neutral_reference(text: str) -> str:
    """The formula rule export applies to text, restated: ' before = + @ tab CR or a
    non-numeric -."""
    if text[:1] in ("=", "+", "@", "\t", "\r"):
        return "'" + text
    if text[:1] == "-":
        try:
            float(text)
        except ValueError:
            return "'" + text
    return text


@pytest.mark.parametrize("algo", ["q", "soft"])
def test_episode_and_q_tables_match_csv_writer(algo):
    seeds = BATCH_ROWS // 400 + 1  # more rows than one batch
    run = train(TrainConfig(algo=algo, episodes=400, seeds=seeds, max_steps=200), run_id="=run,1")
    for columns, table in ((EPISODE_COLUMNS, run.episode_table()), (Q_COLUMNS, run.q_table())):
        expected = ",".join(columns) + "\n" + reference_csv(columns, table, neutral_reference)
        assert to_csv_text(columns, table) == expected
    text = to_csv_text(EPISODE_COLUMNS, run.episode_table())
    assert '\n"\'=run,1",CliffWalking-v1,' in text and "\n'=run,1," not in text  # neutral, then quoted


@pytest.fixture
def db(tmp_path: Path, monkeypatch) -> Path:
    path = tmp_path / "runs.sqlite"
    monkeypatch.setenv("RLINF_DB", str(path))
    return path


TRAIN = [
    "train",
    "--algo",
    "soft",
    "--beta",
    "3",
    "--seeds",
    "3",
    "--episodes",
    "60",
    "--max-steps",
    "300",
]


def test_parquet_has_the_csv_columns_and_values(tmp_path: Path):
    csv_path, pq_path, q_pq = tmp_path / "e.csv", tmp_path / "e.parquet", tmp_path / "q.PARQUET"
    assert main([*TRAIN, "--out", str(csv_path)]) == 0
    assert main([*TRAIN, "--out", str(pq_path), "--q-out", str(q_pq)]) == 0
    assert pq_path.read_bytes()[:4] == b"PAR1" and q_pq.read_bytes()[:4] == b"PAR1"
    assert os.stat(pq_path).st_mode & 0o777 == 0o666 & ~_umask()
    table = pq.read_table(pq_path)
    assert table.column_names == list(EPISODE_COLUMNS)
    assert pq.read_table(q_pq).column_names == list(Q_COLUMNS)
    assert table.schema.field("run_id").type == pa.string()
    assert table.schema.field("seed").type == pa.int64() and table.schema.field("entropy").type == pa.float64()
    frame, from_csv = (
        pd.read_parquet(pq_path),
        pd.read_csv(csv_path, keep_default_na=False, na_values=[""]),
    )
    assert list(frame.columns) == list(from_csv.columns)
    for column in EPISODE_COLUMNS:
        assert frame[column].tolist() == from_csv[column].tolist(), column
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".rlinf-")]


def test_hard_runs_store_beta_as_null(tmp_path: Path):
    path = tmp_path / "q.parquet"
    assert main(["train", "--seeds", "2", "--episodes", "20", "--out", str(path)]) == 0
    beta = pq.read_table(path).column("beta")
    assert beta.null_count == len(beta) == 40


def test_runs_import_reads_parquet_back_to_the_same_csv(tmp_path: Path, db: Path, capsys):
    csv_path, pq_path, again = tmp_path / "e.csv", tmp_path / "e.parquet", tmp_path / "again.csv"
    assert main([*TRAIN, "--out", str(csv_path), "--run-id", "soft3"]) == 0
    assert main([*TRAIN, "--out", str(pq_path), "--run-id", "soft3"]) == 0
    assert main(["runs", "import", str(pq_path)]) == 0
    assert "imported 1 run(s): soft3" in capsys.readouterr().out
    assert main(["runs", "export", "soft3", "--out", str(again)]) == 0
    assert again.read_bytes() == csv_path.read_bytes()
    with RunStore(db) as store:
        assert store.get_run("soft3").status == "imported"
    with RunStore(tmp_path / "other.sqlite") as other:  # the bytes of an upload, as the dashboard has them
        assert transfer.import_csv(other, pq_path.read_bytes()) == ["soft3"]


def test_every_output_named_parquet_is_parquet(tmp_path: Path, db: Path, capsys):
    """README: a name ending in .parquet writes Parquet. `runs export --out/--q-out` and
    `solve --trace` wrote CSV text under such a name; now each is Parquet with the CSV's rows."""
    assert main([*TRAIN, "--save", "--run-id", "soft3"]) == 0
    csv_path, q_csv = tmp_path / "e.csv", tmp_path / "q.csv"
    pq_path, q_pq = tmp_path / "e.parquet", tmp_path / "q.parquet"
    assert main(["runs", "export", "soft3", "--out", str(csv_path), "--q-out", str(q_csv)]) == 0
    assert main(["runs", "export", "soft3", "--out", str(pq_path), "--q-out", str(q_pq)]) == 0
    for parquet, text in ((pq_path, csv_path), (q_pq, q_csv)):
        assert parquet.read_bytes()[:4] == b"PAR1"
        frame, from_csv = pd.read_parquet(parquet), pd.read_csv(text, keep_default_na=False, na_values=[""])
        assert list(frame.columns) == list(from_csv.columns)
        for column in frame.columns:
            assert frame[column].tolist() == from_csv[column].tolist(), (parquet.name, column)
    with RunStore(tmp_path / "other.sqlite") as other:  # and the export imports back
        assert transfer.import_csv(other, pq_path) == ["soft3"]
        assert transfer.episodes_csv(other, ["soft3"]) == csv_path.read_text()

    trace_csv, trace_pq = tmp_path / "tr.csv", tmp_path / "tr.parquet"
    for path in (trace_csv, trace_pq):
        assert main(["solve", "--method", "soft", "--beta", "3", "--trace", str(path)]) == 0
    capsys.readouterr()
    assert trace_pq.read_bytes()[:4] == b"PAR1"
    frame, from_csv = pd.read_parquet(trace_pq), pd.read_csv(trace_csv)
    assert list(frame.columns) == list(from_csv.columns) and len(frame) == len(from_csv) > 0
    for column in frame.columns:
        np.testing.assert_array_equal(frame[column].to_numpy(), from_csv[column].to_numpy(), err_msg=column)

    seeds_csv, seeds_pq = tmp_path / "gs.csv", tmp_path / "gs.parquet"
    goals = ["goals", "--seeds", "2", "--episodes", "30", "--rollouts", "2", "--size", "5"]
    for path in (seeds_csv, seeds_pq):
        assert main([*goals, "--out", str(tmp_path / "g.csv"), "--seeds-out", str(path)]) == 0
    capsys.readouterr()
    assert seeds_pq.read_bytes()[:4] == b"PAR1"
    assert pd.read_parquet(seeds_pq).astype(str).values.tolist() == (
        pd.read_csv(seeds_csv, dtype=str, keep_default_na=False).values.tolist()
    )
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".rlinf-")]


def _episodes(tmp_path: Path) -> pa.Table:
    path = tmp_path / "good.parquet"
    assert main(["train", "--seeds", "2", "--episodes", "5", "--out", str(path)]) == 0
    return pq.read_table(path)


def _replace(table: pa.Table, name: str, values) -> pa.Table:
    return table.set_column(table.column_names.index(name), name, pa.array(values))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.drop_columns(["entropy"]), "missing column(s) entropy"),
        (lambda t: _replace(t, "truncated", [2] * t.num_rows), "column truncated must be 0 or 1"),
        (
            lambda t: _replace(t, "run_id", [None] + ["r"] * (t.num_rows - 1)),
            "column run_id has an empty value (row 1)",
        ),
        (lambda t: _replace(t, "seed", [0.5] * t.num_rows), "column seed must be integers"),
        (lambda t: _replace(t, "env", [1] * t.num_rows), "column env must be text"),
        (
            lambda t: _replace(t, "return", [0.0, math.inf] + [0.0] * (t.num_rows - 2)),
            "column return, row 2: not a finite",
        ),
        (lambda t: t.slice(0, 0), "the Parquet file has no rows"),
    ],
)
def test_bad_parquet_imports_exit_2_with_one_line(tmp_path: Path, db: Path, capsys, change, message):
    path = tmp_path / "bad.parquet"
    pq.write_table(change(_episodes(tmp_path)), path)
    capsys.readouterr()
    assert main(["runs", "import", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rlinf runs: error: ") and message in err and err.count("\n") == 1
    assert main(["runs", "list"]) == 0 and "good" not in capsys.readouterr().out


def test_a_cut_parquet_file_is_refused(tmp_path: Path, db: Path, capsys):
    good = tmp_path / "good.parquet"
    assert main(["train", "--seeds", "2", "--episodes", "5", "--out", str(good)]) == 0
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(good.read_bytes()[:200])
    capsys.readouterr()
    assert main(["runs", "import", str(cut)]) == 2
    assert "not a readable Parquet file" in capsys.readouterr().err


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
