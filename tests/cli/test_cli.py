"""``python -m rlinf`` as a user runs it, in a scratch directory: called in this process
(tests/cli_in_process.py), and as a real subprocess where the process itself is the point (its
entry point, argv bytes) or to show both give the same files, output and exit status."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from rlinf.core.config import RANGES
from rlinf.core.exact import solve
from rlinf.core.mdp import compile_env
from rlinf.store.export import read_episodes_csv
from tests.cli_in_process import rlinf

CONTRACT = "run_id,env,algo,seed,episode,return,length,truncated,epsilon,beta,alpha,gamma"
Q_HEADER = "run_id,seed,state,row,col,action,q,pi"
SMALL = ["--episodes", "25", "--max-steps", "150"]


def process(cwd: Path, *args: str | bytes) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rlinf", *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def ok(cwd: Path, *args: str | bytes) -> subprocess.CompletedProcess:
    proc = rlinf(cwd, *args)
    assert proc.returncode == 0, proc.stderr
    return proc


def rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))


@pytest.mark.parametrize("algo", ["q", "sarsa", "expected_sarsa", "soft"])
def test_train_writes_the_episodes_contract(tmp_path, algo):
    run_id = ["--run-id", "my-run"] if algo == "sarsa" else []
    ok(
        tmp_path,
        "train",
        "--algo",
        algo,
        "--seeds",
        "2",
        "--seed",
        "3",
        *SMALL,
        *run_id,
        "--out",
        "e.csv",
        "--q-out",
        "q.csv",
    )
    text = (tmp_path / "e.csv").read_text(encoding="utf-8")
    assert text.startswith(CONTRACT + ",") or text.startswith(CONTRACT + "\n")
    table = rows(tmp_path / "e.csv")
    assert len(table) == 2 * 25
    assert [(r["seed"], r["episode"]) for r in table] == [(str(s), str(e)) for s in (3, 4) for e in range(25)]
    assert {r["algo"] for r in table} == {algo} and {r["env"] for r in table} == {"CliffWalking-v1"}
    assert {r["truncated"] for r in table} <= {"0", "1"}
    assert all(int(r["length"]) <= 150 for r in table)
    if algo == "soft":
        assert {r["beta"] for r in table} == {"1.0"}
    else:
        assert {r["beta"] for r in table} == {""}
    assert float(table[0]["epsilon"]) == 0.9 and float(table[1]["epsilon"]) == pytest.approx(0.899)
    assert {r["alpha"] for r in table} == {"0.8"} and {r["gamma"] for r in table} == {"0.95"}
    if run_id:
        assert {r["run_id"] for r in table} == {"my-run"}
    back = read_episodes_csv(tmp_path / "e.csv")  # our own strict reader accepts our own files
    assert back["seed"].size == 50
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.csv", "q.csv"]
    assert_q_table(tmp_path / "q.csv", run_id[1] if run_id else table[0]["run_id"])


def assert_q_table(path: Path, run_id: str) -> None:
    assert path.read_text(encoding="utf-8").splitlines()[0] == Q_HEADER
    table = rows(path)
    assert len(table) == 2 * 48 * 4 and {r["run_id"] for r in table} == {run_id}
    mass: dict[tuple[str, str], float] = defaultdict(float)
    for r in table:
        mass[(r["seed"], r["state"])] += float(r["pi"])
        assert divmod(int(r["state"]), 12) == (int(r["row"]), int(r["col"]))
    assert len(mass) == 2 * 48
    assert all(abs(m - 1.0) < 1e-9 for m in mass.values())


def test_same_command_gives_byte_identical_files(tmp_path):
    args = ["train", "--env", "CliffWalkingSlippery-v1", "--algo", "soft", "--seeds", "2", *SMALL]
    ok(tmp_path, *args, "--out", "a.csv", "--q-out", "qa.csv")
    ok(tmp_path, *args, "--out", "b.csv", "--q-out", "qb.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "qa.csv").read_bytes() == (tmp_path / "qb.csv").read_bytes()


def test_seed_block_equals_the_single_seed_run(tmp_path):
    common = ["train", "--env", "CliffWalkingSlippery-v1", "--algo", "expected_sarsa", *SMALL]
    ok(tmp_path, *common, "--seeds", "3", "--seed", "5", "--out", "many.csv")
    many = rows(tmp_path / "many.csv")
    for j in range(3):
        ok(tmp_path, *common, "--seeds", "1", "--seed", str(5 + j), "--out", f"one{j}.csv")
        block = [{k: v for k, v in r.items() if k != "run_id"} for r in many[25 * j : 25 * (j + 1)]]
        single = [{k: v for k, v in r.items() if k != "run_id"} for r in rows(tmp_path / f"one{j}.csv")]
        assert block == single


def test_solve_json(tmp_path):
    out = json.loads(ok(tmp_path, "solve", "--env", "CliffWalking-v1", "--method", "hard", "--json").stdout)
    assert {"v_start", "expected_return", "expected_length"} <= out.keys()
    assert out["v_start"] == pytest.approx(-(1 - 0.95**13) / 0.05)
    assert out["expected_return"] == pytest.approx(-13) and out["expected_length"] == pytest.approx(13)
    posterior = json.loads(
        ok(
            tmp_path,
            "solve",
            "--env",
            "CliffWalkingSlippery-v1",
            "--method",
            "posterior",
            "--beta",
            "10",
            "--gamma",
            "0.9",
            "--json",
        ).stdout
    )
    mdp = compile_env("CliffWalkingSlippery-v1")
    assert posterior["v_start"] == solve(mdp, "posterior", beta=10, gamma=0.9).v_start(mdp)
    text = ok(tmp_path, "solve", "--method", "soft", "--beta", "10").stdout
    assert "V(start)" in text and "expected return" in text
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [[], ["train"], ["solve"]])
def test_help(tmp_path, command):
    proc = ok(tmp_path, *command, "--help")
    assert "usage:" in proc.stdout and proc.stderr == ""


def test_help_as_a_process(tmp_path):
    proc = process(tmp_path, "--help")
    assert proc.returncode == 0 and proc.stdout == rlinf(tmp_path, "--help").stdout and proc.stderr == ""


def test_train_as_a_process_writes_what_the_call_in_this_process_writes(tmp_path):
    args = ["train", "--algo", "soft", "--seeds", "2", *SMALL, "--run-id", "r", "--out", "e.csv", "--q-out", "q.csv"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    real, here = process(tmp_path / "a", *args), rlinf(tmp_path / "b", *args)
    assert (real.returncode, real.stderr) == (0, "")
    assert (real.returncode, real.stdout, real.stderr) == (here.returncode, here.stdout, here.stderr)
    for name in ("e.csv", "q.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


BAD_TRAIN = {
    "unknown env": ["--env", "NoSuchEnv-v0"],
    "env without P": ["--env", "CartPole-v1"],
    "module env id": ["--env", "nosuchmodule:Env-v0"],
    "alpha 0": ["--alpha", "0"],
    "alpha 1.5": ["--alpha", "1.5"],
    "alpha text": ["--alpha", "fast"],
    "gamma -0.1": ["--gamma", "-0.1"],
    "gamma 1.1": ["--gamma", "1.1"],
    "beta 0": ["--beta", "0"],
    "beta -1": ["--beta", "-1"],
    "eps-start 1.5": ["--eps-start", "1.5"],
    "eps-end -0.1": ["--eps-end", "-0.1"],
    "eps-decay inf": ["--eps-decay", "inf"],
    "episodes 0": ["--episodes", "0"],
    "last seed above 2**62": ["--seed", str(2**62), "--seeds", "2"],
    "max-steps 0": ["--max-steps", "0"],
    "unknown algo": ["--algo", "ppo"],
    "missing dir": ["--out", "nowhere/e.csv"],
    "out is a dir": ["--out", "adir"],
    "q-out is a dir": ["--q-out", "adir"],
}


@pytest.mark.parametrize("case", list(BAD_TRAIN))
def test_bad_train_input_exits_2_with_one_line_and_no_file(tmp_path, case):
    (tmp_path / "adir").mkdir()
    args = ["train", "--episodes", "3", "--max-steps", "20", "--out", "e.csv", *BAD_TRAIN[case]]
    proc = rlinf(tmp_path, *args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], proc.stderr
    assert proc.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir"]
    assert list((tmp_path / "adir").iterdir()) == []


@pytest.mark.parametrize("case", ["alpha text", "unknown env", "missing dir"])
def test_bad_train_input_as_a_process_exits_2_with_the_same_line(tmp_path, case):
    args = ["train", "--episodes", "3", "--max-steps", "20", "--out", "e.csv", *BAD_TRAIN[case]]
    real, here = process(tmp_path, *args), rlinf(tmp_path, *args)
    assert (real.returncode, real.stdout, real.stderr) == (here.returncode, here.stdout, here.stderr)
    assert real.returncode == 2 and len(real.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_missing_out_is_one_line_as_a_process(tmp_path):
    proc = process(tmp_path, "train", "--episodes", "3")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "--out" in proc.stderr


def test_unencodable_run_id_is_a_clean_failure_as_a_process(tmp_path):
    """A run id holding bytes that are not UTF-8 (surrogate-escaped by Python) cannot be written:
    one line, exit 2, and no half-written or temporary file."""
    proc = subprocess.run(
        [sys.executable, "-m", "rlinf", "train", *SMALL, "--out", "e.csv", "--run-id", b"bad\xff"],
        cwd=tmp_path,
        capture_output=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args",
    [
        ["--env", "CartPole-v1"],
        ["--env", "NoSuchEnv-v0"],
        ["--gamma", "1.1"],
        ["--beta", "0"],
        ["--method", "soft", "--beta", "20000"],  # outside the range the rest of rlinf holds and tests
        ["--method", "posterior", "--beta", "1e-4"],
        ["--method", "greedy"],
    ],
)
def test_bad_solve_input_exits_2_with_one_line(tmp_path, args):
    proc = rlinf(tmp_path, "solve", *args)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and proc.stdout == ""
    if "--beta" in args and args[args.index("--beta") + 1] != "0":
        assert "beta must be in [0.001, 10000]" in proc.stderr


@pytest.mark.parametrize(
    "args, reason",
    [
        (["--episodes", "0", "--budget", "0.1"], "episodes must be in 1.."),
        (["--budget", "0"], "budget must be a number of seconds > 0"),
        (["--budget", "nan"], "budget must be a number of seconds > 0"),
        (["--seeds", "0"], "seeds must be in 1.."),
    ],
)
def test_bad_bench_input_exits_2_before_any_timing(capsys, args, reason):
    """These crashed with ZeroDivisionError (exit 1), or printed half the tables first."""
    from bench.__main__ import main as bench_main

    assert bench_main(args) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.strip().splitlines() == [err.strip()]
    assert reason in err


def test_bench_help(capsys):
    from bench.__main__ import main as bench_main

    with pytest.raises(SystemExit) as done:
        bench_main(["--help"])
    assert done.value.code == 0
    assert "usage: python -m bench" in capsys.readouterr().out


def test_train_and_sweep_flags_come_from_the_config_fields_once():
    """Each flag's type, default and help come from TrainConfig (declared once, not per command)."""
    from rlinf.cli.common import SWEEP_FLAGS, TRAIN_FLAGS
    from rlinf.cli.flags import field_docs
    from rlinf.cli.main import _parser
    from rlinf.core.config import TrainConfig

    parser = _parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    base = TrainConfig()
    for command, names, overrides in (("train", TRAIN_FLAGS, {}), ("sweep", SWEEP_FLAGS, {"seeds": 5})):
        actions = {a.dest: a for a in sub[command]._actions}
        for name in names:
            action = actions[name]
            assert action.default == overrides.get(name, getattr(base, name)), (command, name)
            assert field_docs()[name].split(";")[0].rstrip(".")[:30] in action.help, (command, name)
    assert field_docs()["alpha"] == "step size α"  # its spec on TrainConfig (rlinf.core.params)


def test_goals_and_finetune_flags_come_from_the_multigoal_config_fields():
    """goals/finetune keep their flag names (a public contract) while each config flag's type,
    default and help come from MultiGoalConfig's field and its docstring."""
    from dataclasses import fields

    from rlinf.cli.flags import field_docs
    from rlinf.cli.main import _parser
    from rlinf.study.multigoal import MultiGoalConfig

    sub = next(a for a in _parser()._actions if a.dest == "command").choices
    base, names = MultiGoalConfig(), {f.name for f in fields(MultiGoalConfig)}
    common = {"--seeds", "--seed", "--beta", "--size", "--hard-policy", "--perturb", "--out", "--ray"}
    expected = {
        "goals": common | {"--episodes", "--rollouts", "--seeds-out"},
        "finetune": common
        | {"--goal", "--pretrain", "--episodes", "--finetune-eps", "--threshold", "--hold", "--replicates", "--json"},
    }
    for command, flags in expected.items():
        actions = [a for a in sub[command]._actions if a.dest != "help"]
        assert {a.option_strings[0] for a in actions} == flags, command
        generated = [a for a in actions if a.dest in names]
        assert len(generated) == {"goals": 8, "finetune": 12}[command], command
        for action in generated:
            assert action.default == getattr(base, action.dest), (command, action.dest)
            doc = field_docs(MultiGoalConfig)[action.dest].rstrip(".")
            assert action.help.startswith(doc[:30]), (command, action.dest)


def test_the_summary_line_names_the_episodes_it_averages(tmp_path):
    """A 20-episode run's summary is the mean of its last 20 episodes, and says so (it said 100)."""
    out = ok(tmp_path, "train", "--episodes", "20", "--seeds", "2", "--out", "e.csv").stdout
    table = rows(tmp_path / "e.csv")
    mean = sum(float(r["return"]) for r in table) / len(table)
    assert f"mean return of the last 20 episodes {mean:.2f}" in out


def test_goals_refuses_zero_rollouts_with_its_own_reason(tmp_path):
    proc = rlinf(tmp_path, "goals", "--rollouts", "0", "--seeds", "2", "--out", "g.csv")
    assert proc.returncode == 2 and proc.stdout == ""
    # MultiGoalConfig.validate's words (the one check; cli.py said "at least 1" before it deferred to it)
    assert proc.stderr.strip().splitlines() == [f"rlinf goals: error: rollouts must be in {RANGES['episodes']}, got 0"]
    assert list(tmp_path.iterdir()) == []
