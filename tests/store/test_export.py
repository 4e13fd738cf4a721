"""CSV out and in: the public columns, exact float round trips, a strict reader for untrusted
files (one-line TableFileError for each way a file can be wrong) and atomic writes."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from rlinf.core.config import TrainConfig
from rlinf.core.training import train
from rlinf.store.export import (
    EPISODE_COLUMNS,
    Q_COLUMNS,
    TableFileError,
    read_episodes_csv,
    to_csv_text,
    write_csv,
)

CONTRACT = "run_id,env,algo,seed,episode,return,length,truncated,epsilon,beta,alpha,gamma"


@pytest.fixture(scope="module")
def soft_run():
    return train(TrainConfig(algo="soft", episodes=40, seeds=2, seed=4, beta=3.0, max_steps=300))


@pytest.fixture(scope="module")
def q_run():
    return train(TrainConfig(algo="q", env="FrozenLake-v1", episodes=30, seeds=2))


def good_text(run) -> str:
    return to_csv_text(EPISODE_COLUMNS, run.episode_table())


def assert_tables_equal(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for column in a:
        x, y = np.asarray(a[column]), np.asarray(b[column])
        if x.dtype.kind == "f" or y.dtype.kind == "f":
            np.testing.assert_array_equal(x.astype(float), y.astype(float), err_msg=column)
        else:
            assert x.tolist() == y.tolist(), column


def test_headers_are_the_contract(soft_run):
    assert ",".join(EPISODE_COLUMNS).startswith(CONTRACT)
    assert good_text(soft_run).startswith(CONTRACT)
    assert ",".join(Q_COLUMNS) == "run_id,seed,state,row,col,action,q,pi"


@pytest.mark.parametrize("run_name", ["soft_run", "q_run"])
def test_round_trip_is_exact(request, run_name):
    run = request.getfixturevalue(run_name)
    table = run.episode_table()
    back = read_episodes_csv(to_csv_text(EPISODE_COLUMNS, table).encode())
    assert_tables_equal(table, back)
    assert np.isnan(back["beta"]).all() == (not run.config.uses_beta)


def test_floats_round_trip_bit_for_bit(soft_run):
    rng = np.random.default_rng(0)
    table = dict(soft_run.episode_table())
    n = len(table["seed"])
    awkward = np.array([0.1 + 0.2, 1 / 3, 1e-300, 5e-324, -1.7976931348623157e308, 2.0**-30, -0.0])
    values = np.concatenate([awkward, rng.normal(size=n) * 10.0 ** rng.integers(-12, 12, size=n)])[:n]
    for column in ("return", "epsilon", "alpha", "gamma", "entropy", "beta"):
        table[column] = rng.permutation(values)
    back = read_episodes_csv(to_csv_text(EPISODE_COLUMNS, table).encode())
    for column in ("return", "epsilon", "alpha", "gamma", "entropy", "beta"):
        assert back[column].tobytes() == np.asarray(table[column], dtype=float).tobytes(), column


def test_write_then_read_a_file(tmp_path, soft_run):
    path = tmp_path / "episodes.csv"
    text = good_text(soft_run)
    write_csv(path, text)
    assert path.read_text(encoding="utf-8") == text
    assert_tables_equal(read_episodes_csv(path), read_episodes_csv(str(path)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episodes.csv"]


# -- the strict reader -------------------------------------------------------------------------


def lines_of(run) -> list[str]:
    return good_text(run).splitlines()


def mutate_cell(text_lines: list[str], row: int, column: str, value: str) -> bytes:
    header = text_lines[0].split(",")
    cells = text_lines[row].split(",")
    cells[header.index(column)] = value
    return "\n".join(text_lines[:row] + [",".join(cells)] + text_lines[row + 1 :]).encode() + b"\n"


def drop_column(text_lines: list[str], column: str) -> bytes:
    j = text_lines[0].split(",").index(column)
    return "\n".join(",".join(c for i, c in enumerate(line.split(",")) if i != j) for line in text_lines).encode()


def bad_files(run) -> dict[str, tuple[bytes, str]]:
    lines = lines_of(run)
    header = lines[0].split(",")
    swapped = header.copy()
    swapped[5], swapped[6] = swapped[6], swapped[5]
    return {
        "swapped header": ("\n".join([",".join(swapped)] + lines[1:]).encode(), "wrong header"),
        "renamed column": ("\n".join([lines[0].replace(",return,", ",reward,")] + lines[1:]).encode(), "return"),
        "missing column": (drop_column(lines, "alpha"), "alpha"),
        "text in return": (mutate_cell(lines, 3, "return", "lots"), "return"),
        "nan in return": (mutate_cell(lines, 3, "return", "nan"), "finite"),
        "inf in epsilon": (mutate_cell(lines, 3, "epsilon", "inf"), "epsilon"),
        "2 in truncated": (mutate_cell(lines, 2, "truncated", "2"), "truncated"),
        "float in length": (mutate_cell(lines, 2, "length", "3.5"), "length"),
        "empty run id": (mutate_cell(lines, 2, "run_id", ""), "run_id"),
        "duplicate row": ("\n".join(lines + [lines[5]]).encode(), "duplicate"),
        "ragged row": ("\n".join(lines + [lines[5] + ",extra"]).encode(), "fields"),
        "header only": (lines[0].encode() + b"\n", "no rows"),
        "empty": (b"", "empty"),
        "nul bytes": (b"\x00\x01\x02binary\x00" * 50, "binary"),
        "nul late": ("\n".join(lines).encode() + b"\n" + b"x" * 70_000 + b"\x00\n", "binary"),
        "latin-1": ("\n".join(lines).replace("CliffWalking", "Cl\xeffWalking").encode("latin-1"), "UTF-8"),
        "png": (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4, "CSV"),
        "giant field": ((lines[0] + "\n" + "x" * 200_000 + "," + ",".join(lines[1].split(",")[1:])).encode(), "CSV"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "swapped header",
        "renamed column",
        "missing column",
        "text in return",
        "nan in return",
        "inf in epsilon",
        "2 in truncated",
        "float in length",
        "empty run id",
        "duplicate row",
        "ragged row",
        "header only",
        "empty",
        "nul bytes",
        "nul late",
        "latin-1",
        "png",
        "giant field",
    ],
)
def test_strict_reader_rejects_with_one_line(soft_run, case):
    data, word = bad_files(soft_run)[case]
    with pytest.raises(TableFileError) as info:
        read_episodes_csv(data)
    message = str(info.value)
    assert word.lower() in message.lower(), message
    assert "\n" not in message and message.strip() == message and len(message) < 400


def test_strict_reader_limits_size_with_a_readable_message(tmp_path, soft_run):
    data = good_text(soft_run).encode()
    with pytest.raises(TableFileError, match=r"limited to 1000 bytes") as info:
        read_episodes_csv(data, max_bytes=1000)
    assert "\n" not in str(info.value)
    path = tmp_path / "big.csv"
    path.write_bytes(data)
    with pytest.raises(TableFileError, match=r"KiB: imports are limited to 2.0 KiB"):
        read_episodes_csv(path, max_bytes=2048)
    assert read_episodes_csv(path, max_bytes=len(data))["seed"].size == 80


def test_strict_reader_on_paths_that_are_not_files(tmp_path):
    with pytest.raises(TableFileError, match="cannot read"):
        read_episodes_csv(tmp_path / "missing.csv")
    with pytest.raises(TableFileError, match="cannot read"):
        read_episodes_csv(tmp_path)


# -- atomic writes -----------------------------------------------------------------------------


def test_failed_write_leaves_no_temp_file_and_keeps_the_old_file(tmp_path, soft_run):
    path = tmp_path / "episodes.csv"
    write_csv(path, "old\n")
    with pytest.raises(TableFileError) as info:
        write_csv(path, good_text(soft_run) + "\ud800\n")  # a lone surrogate cannot be encoded
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episodes.csv"]
    assert path.read_text() == "old\n"
    write_csv(path, "new\n")
    assert path.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episodes.csv"]


def test_unwritable_targets_fail_before_anything_is_created(tmp_path):
    (tmp_path / "adir").mkdir()
    with pytest.raises(TableFileError, match="directory"):
        write_csv(tmp_path / "adir", "x\n")
    with pytest.raises(TableFileError, match="does not exist"):
        write_csv(tmp_path / "nowhere" / "e.csv", "x\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir"]
    assert list((tmp_path / "adir").iterdir()) == []


def test_written_file_has_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    path = tmp_path / "e.csv"
    write_csv(path, "x\n")
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_q_table_csv_rows_and_policy(soft_run, q_run):
    for run in (soft_run, q_run):
        table = run.q_table()
        text = to_csv_text(Q_COLUMNS, table)
        lines = text.splitlines()
        n_s, n_a = run.mdp.n_states, run.mdp.n_actions
        assert lines[0] == ",".join(Q_COLUMNS) and len(lines) == 1 + 2 * n_s * n_a
        pi = np.asarray(table["pi"], dtype=float).reshape(2, n_s, n_a)
        np.testing.assert_allclose(pi.sum(axis=2), 1.0, atol=1e-12)
        np.testing.assert_array_equal(np.asarray(table["q"], dtype=float).reshape(2, n_s, n_a), run.state.q)
        rows, cols = run.mdp.grid.shape
        state = np.asarray(table["state"])
        assert (np.asarray(table["row"]) == state // cols).all() and (np.asarray(table["col"]) == state % cols).all()
        assert math.isfinite(float(lines[1].split(",")[6]))
