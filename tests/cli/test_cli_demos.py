"""``rlinf demos …`` and ``rlinf irl …``: the flags and output named in issue 25 are a contract;
bad input exits 2 with one line."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from rlinf.cli import main
from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.policy import softmax_policy
from rlinf.store.demos import write_demos_csv

FIT_KEYS = {"beta", "beta_low", "beta_high", "loglik_per_step", "eps_greedy_loglik_per_step", "eps"}


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def demo_file(tmp_path: Path, cliff_mdp, db) -> Path:
    pi = softmax_policy(solve(cliff_mdp, "soft", beta=3.0, gamma=0.95).q)
    path = tmp_path / "demos.csv"
    write_demos_csv(path, demos.sample(cliff_mdp, pi, episodes=20, max_steps=200, seed=0, demo_id="soft3"))
    return path


def test_fit_prints_one_json_object_with_the_contract_keys(capsys, demo_file):
    code, out, _ = run(capsys, "demos", "fit", str(demo_file), "--env", "CliffWalking-v1", "--json")
    assert code == 0 and len(out.splitlines()) == 1
    result = json.loads(out)
    assert FIT_KEYS <= set(result)
    assert result["beta_low"] < 3.0 < result["beta_high"]  # sampled at β = 3
    assert result["loglik_per_step"] > result["eps_greedy_loglik_per_step"] and result["winner"] == "soft"
    assert 0 < result["eps"] < 1 and result["n_steps"] == len(demo_file.read_text().splitlines()) - 1
    assert result["beta_is"] == "argmax of the exact profile"
    assert result["beta_flat_low"] <= result["beta"] <= result["beta_flat_high"] and result["beta_flat"] is False


def test_irl_writes_state_row_col_reward_and_its_likelihood(capsys, demo_file, tmp_path):
    out_csv = tmp_path / "reward.csv"
    code, out, _ = run(capsys, "irl", str(demo_file), "--env", "CliffWalking-v1", "--out", str(out_csv), "--json")
    assert code == 0
    rows = list(csv.DictReader(io.StringIO(out_csv.read_text())))
    assert out_csv.read_text().splitlines()[0] == "state,row,col,reward,entries,identified" and len(rows) == 48
    assert (rows[37]["row"], rows[37]["col"]) == ("3", "1")
    # the cell each demonstrated move enters, by the grid's geometry (a cliff cell is entered, then left)
    moves = {0: (-1, 0), 1: (0, 1), 2: (1, 0), 3: (0, -1)}
    entered = np.zeros(48)
    for step in csv.DictReader(io.StringIO(demo_file.read_text())):
        r, c = divmod(int(step["state"]), 12)
        dr, dc = moves[int(step["action"])]
        entered[min(max(r + dr, 0), 3) * 12 + min(max(c + dc, 0), 11)] += 1
    np.testing.assert_allclose([float(x["entries"]) for x in rows], entered)
    assert [x["identified"] for x in rows] == ["true" if e > 0 else "false" for e in entered]
    assert "false" in {x["identified"] for x in rows}  # soft β = 3 play leaves cells unentered
    result = json.loads(out)
    assert (
        result["converged"]
        and result["loglik"] < 0
        and result["loglik_per_step"] == pytest.approx(result["loglik"] / result["n_steps"])
        and result["not_identified"] == int((entered == 0).sum())
    )
    code, out, _ = run(capsys, "irl", str(demo_file), "--env", "CliffWalking-v1", "--out", str(out_csv))
    assert code == 0 and "nats per step" in out and not out.startswith("{")


def test_demos_import_list_export_round_trip(capsys, demo_file, tmp_path):
    code, out, _ = run(capsys, "demos", "import", str(demo_file), "--env", "CliffWalking-v1")
    assert code == 0 and "soft3" in out
    code, out, _ = run(capsys, "demos", "list", "--json")
    (listed,) = [json.loads(line) for line in out.splitlines()]
    assert listed["demo_id"] == "soft3" and listed["episodes"] == 20 and listed["owner"] == "cli"
    back = tmp_path / "back.csv"
    assert run(capsys, "demos", "export", "soft3", "--out", str(back))[0] == 0
    assert back.read_bytes() == demo_file.read_bytes()


def edited(path: Path, row: int, column: str, value: str) -> Path:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    out = path.with_name(f"bad-{column}-{value}.csv")
    out.write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (lambda f: ["demos", "fit", str(f), "--env", "NoSuchEnv-v0", "--json"], "unknown env 'NoSuchEnv-v0'"),
        (lambda f: ["demos", "fit", str(f.with_name("missing.csv")), "--env", "CliffWalking-v1"], "cannot read"),
        (lambda f: ["demos", "fit", str(edited(f, 3, "action", "7")), "--env", "CliffWalking-v1"], "out of range"),
        (lambda f: ["demos", "fit", str(edited(f, 1, "state", "37")), "--env", "CliffWalking-v1"], "in state 37"),
        (lambda f: ["demos", "fit", str(edited(f, 2, "next_state", "3")), "--env", "CliffWalking-v1"], "cannot lead"),
        (lambda f: ["irl", str(f), "--env", "CliffWalking-v1", "--out", "r.csv", "--gamma", "1"], "--gamma must be"),
        (lambda f: ["demos", "import", str(f), "--env", "FrozenLake-v1"], "FrozenLake-v1"),
        (lambda f: ["demos", "export", "nobody", "--out", str(f.with_name("x.csv"))], "no demonstration set"),
    ],
    ids=["unknown-env", "no-file", "action", "unreachable", "transition", "gamma", "wrong-world", "unknown-set"],
)
def test_bad_input_exits_2_with_one_line(capsys, demo_file, argv, message):
    code, out, err = run(capsys, *argv(demo_file))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and message in err


def test_a_file_that_is_not_demonstrations_exits_2(capsys, tmp_path, db):
    episodes = tmp_path / "episodes.csv"
    episodes.write_text("run_id,env,algo,seed,episode,return\nr,CliffWalking-v1,q,0,0,-13\n")
    code, _, err = run(capsys, "demos", "fit", str(episodes), "--env", "CliffWalking-v1")
    assert code == 2 and "not a demonstrations CSV" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["fit", "import"])
def test_negative_episode_numbers_exit_2(capsys, demo_file, command):
    rows = list(csv.reader(io.StringIO(demo_file.read_text())))
    column = rows[0].index("episode")
    for row in rows[1:]:
        row[column] = str(-1 - int(row[column]))  # every episode renumbered -1, -2, …: still one per number
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(rows)
    demo_file.write_text(out.getvalue())
    code, stdout, err = run(capsys, "demos", command, str(demo_file), "--env", "CliffWalking-v1")
    assert code == 2 and stdout == ""
    assert len(err.strip().splitlines()) == 1 and "is negative (episodes count from 0)" in err
