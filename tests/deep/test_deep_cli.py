"""``rlinf deep ...`` through the real main CLI: episode rows that add up to the logged steps, the
Parquet twin, one-line errors with exit 2, and the install hint when the extra is missing."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from rlinf.cli.main import main
from rlinf.core.columns import EPISODE_COLUMNS


def test_train_writes_episode_rows_with_the_tabular_columns_plus_step(tmp_path, capsys):
    out = tmp_path / "episodes.csv"
    code = main(["deep", "train", "--algo", "soft-dqn", "--seeds", "2", "--steps", "800", "--out", str(out)])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == [*EPISODE_COLUMNS, "step"]
    assert summary["episodes"] == len(rows)
    for seed in ("0", "1"):
        mine = [r for r in rows if r["seed"] == seed]
        assert [int(r["episode"]) for r in mine] == list(range(len(mine)))
        steps = [int(r["step"]) for r in mine]
        assert steps == sorted(steps) and steps[-1] <= 800
        # 4 envs per seed: the episodes that ended cover at most every env step taken
        assert sum(int(r["length"]) for r in mine) <= 800
        for r in mine:
            assert 1 <= int(r["length"]) <= 30
            assert int(r["truncated"]) == 0 or int(r["length"]) == 30  # the cap is 30 steps
            assert float(r["beta"]) == 0.1 and r["alpha"] == "" and float(r["gamma"]) == 0.99
            assert 0 <= float(r["entropy"]) <= np.log(9) + 1e-6
            assert r["algo"] == "soft-dqn" and r["env"] == "rlinf/MultiGoalDiscrete-v0"


def test_a_parquet_path_gets_the_same_columns(tmp_path, capsys):
    out = tmp_path / "episodes.parquet"
    assert main(["deep", "train", "--algo", "dqn", "--seeds", "1", "--steps", "240", "--out", str(out)]) == 0
    table = pq.read_table(out)
    assert table.column_names == [*EPISODE_COLUMNS, "step"]
    assert table.num_rows == json.loads(capsys.readouterr().out)["episodes"] >= 240 // 30
    assert table.column("beta").null_count == table.num_rows  # a hard run has no β
    assert table.column("epsilon").null_count == 0


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--algo", "dqn", "--steps", "0"], "--steps must be in"),
        (["--algo", "sac", "--beta", "-1"], "--beta must be a finite number > 0"),
        (
            ["--algo", "sac", "--env", "rlinf/MultiGoalDiscrete-v0", "--steps", "16"],
            "sac needs a world with continuous",
        ),
        (["--algo", "dqn", "--env", "module:Evil-v0"], "argument --env: invalid choice"),
        (["--algo", "dqn", "--autotune", "--steps", "16"], "--autotune is SAC's"),
        (["--algo", "td3", "--beta", "2", "--steps", "16"], "--beta is soft DQN's and SAC's"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, says, capsys):
    try:
        code = main(["deep", "train", *argv])
    except SystemExit as exc:  # argparse's own choices (--env): checked before anything is made
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1


def test_without_jax_the_command_says_how_to_install_the_extra(tmp_path):
    """A real interpreter where importing jax fails: rlinf imports, deep --help works, train says one line."""
    blocker = tmp_path / "sitecustomize.py"
    blocker.write_text(
        "import importlib.abc, sys\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('jax', 'jaxlib', 'optax', 'equinox'):\n"
        "            raise ImportError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
    )
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    code = "import rlinf, rlinf.deep, sys; from rlinf.cli.main import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", code, "deep", "train", "--algo", "dqn"], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "rlinf deep train: error: the deep learners need JAX: pip install '.[deep]' (or pip install 'rlinf[deep]')"
    ]
