"""Issue 10 §1: the as-printed mode is the study's appendix code, and the default is unchanged.

The references here are independent of rlinf's kernels: the appendix's ``q_learning`` /
``soft_q_learning`` ported line by line (rlinf.study.appendix, numpy stepping gymnasium's real
CliffWalking-v1), and a value iteration over gymnasium's own ``P`` table in which the Q rows of states the agent never
stands in stay 0 (the study's terminal convention).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import time

import gymnasium as gym
import numpy as np
import pytest

from rlinf.cli import main
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.training import hyper_of, train
from rlinf.live import RunManager
from rlinf.store import resume, transfer
from rlinf.store.export import EPISODE_COLUMNS, to_csv_text
from rlinf.store.runstore import RunStore
from rlinf.study.appendix import q_learning, soft_q_learning

ENV = "CliffWalking-v1"
EPISODES_HEADER = "run_id,env,algo,seed,episode,return,length,truncated,epsilon,beta,alpha,gamma,entropy,world_rev"
Q_HEADER = "run_id,seed,state,row,col,action,q,pi"
SWEEP_HEADER = (
    "env,algo,beta,gamma,alpha,seeds,episodes,tail,band,max_steps,return_mean,return_lo,return_hi,"
    "length_mean,length_lo,length_hi,entropy_mean,entropy_lo,entropy_hi,truncated,"
    "exact_return,exact_length,exact_entropy"
)
PORT_SEEDS = 30
"""Seeds of the Python port (slow: about 60,000 steps/s)."""
KERNEL_SEEDS = 300
"""Seeds of the kernel (fast), so the comparison's noise is the port's."""
T_LIMIT = 3.0
"""|Welch t| below this counts as the same distribution; above it, as different."""


def port(fn, seeds: int, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """Returns float[seeds, episodes] and Q float[seeds, S, A] of the port, np.random seeded per seed."""
    env = gym.make(ENV)
    tables, returns = [], []
    for seed in range(seeds):
        np.random.seed(seed)
        q_table, acc_rewards = fn(env, **kwargs)
        tables.append(q_table)
        returns.append(acc_rewards)
    return np.array(returns), np.array(tables)


def welch_t(a: np.ndarray, b: np.ndarray) -> float:
    return float((a.mean() - b.mean()) / math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size))


# Short runs of the appendix functions with their own α = 1, γ = 0.99, and ε from 0.7 down by
# 0.03 per episode: about 2,500 steps per seed, where the tie rule still moves the returns by
# about 8 standard errors at 30 seeds (at the study's α = 0.8 it takes ~40 long episodes).
SHORT = {"alpha": 1.0, "gamma": 0.99, "episodes": 20, "max_epsilon": 0.7, "min_epsilon": 0.1, "descent_ratio": 0.03}


def kernel(algo: str, as_printed: bool, beta: float = 1.0, seeds: int = KERNEL_SEEDS, **kw) -> tuple:
    config = TrainConfig(
        env=ENV,
        algo=algo,
        beta=beta,
        seeds=seeds,
        episodes=kw["episodes"],
        alpha=kw["alpha"],
        gamma=kw["gamma"],
        eps_start=kw["max_epsilon"],
        eps_end=kw["min_epsilon"],
        eps_decay=kw["descent_ratio"],
        as_printed=as_printed,
    )
    run = train(config)
    return run.history.returns[:, : run.history.n], run.state.q, run.history


def halves(returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each seed's mean return over the first and over the second half of its episodes."""
    n = returns.shape[1] // 2
    return returns[:, :n].mean(axis=1), returns[:, n:].mean(axis=1)


# ------------------------------------------------------------------ (a) kernel vs the port
def test_greedy_q_learning_is_the_appendix_code_exactly() -> None:
    """With ε = 0 the appendix's Q-learning is deterministic: np.argmax takes the first index.
    The as-printed kernel gives the same returns and the same Q-table, bit for bit; the default
    (ties broken at random) does not."""
    kw = {"alpha": 0.8, "gamma": 0.95, "episodes": 20, "max_epsilon": 0.0, "min_epsilon": 0.0, "descent_ratio": 0.0}
    want_returns, want_q = port(q_learning, 1, **kw)
    returns, q, _ = kernel("q", True, seeds=1, **kw)
    assert returns[0].tolist() == want_returns[0].tolist()
    assert np.array_equal(q[0], want_q[0])
    default_returns, _, _ = kernel("q", False, seeds=1, **kw)
    assert default_returns[0].tolist() != want_returns[0].tolist()


@pytest.mark.slow  # the port steps gymnasium from Python: 30 seeds
def test_q_learning_matches_the_port_in_distribution() -> None:
    port_returns, _ = port(q_learning, PORT_SEEDS, **SHORT)
    printed, _, history = kernel("q", True, **SHORT)
    default, _, _ = kernel("q", False, **SHORT)
    for ours, theirs in zip(halves(printed), halves(port_returns)):
        assert abs(welch_t(ours, theirs)) < T_LIMIT, (ours.mean(), theirs.mean())
    # the comparison has the power to see the tie rule: the default's early returns differ
    assert abs(welch_t(halves(default)[0], halves(port_returns)[0])) > T_LIMIT
    assert not history.truncated.any() and np.all(history.entropy[:, : history.n] == 0.0)


@pytest.mark.slow
def test_soft_q_learning_matches_the_port_in_distribution() -> None:
    """Soft Q bootstraps the goal's never-updated row, log Σ exp 0 = log 4: with α = 1 the cell
    above the goal learns Q(35, down) = −β + γ·log 4 in every seed, port and kernel alike."""
    beta = 2.0
    port_returns, port_q = port(soft_q_learning, PORT_SEEDS, beta=beta, **SHORT)
    printed, q, history = kernel("soft", True, beta=beta, **SHORT)
    _, default_q, _ = kernel("soft", False, beta=beta, **SHORT)
    above_goal = -beta + SHORT["gamma"] * math.log(4)
    assert np.allclose(port_q[:, 35, 2], above_goal, rtol=0, atol=1e-12)
    assert np.allclose(q[:, 35, 2], above_goal, rtol=0, atol=1e-12)
    assert np.allclose(default_q[:, 35, 2], -beta, rtol=0, atol=1e-12)  # masked: V(goal) = 0
    for ours, theirs in zip(halves(printed), halves(port_returns)):
        assert abs(welch_t(ours, theirs)) < T_LIMIT, (ours.mean(), theirs.mean())
    assert abs(welch_t(q[:, 36, 0], port_q[:, 36, 0])) < T_LIMIT  # Q(start, up) after 20 episodes
    assert not history.truncated.any()


# ------------------------------------------------------------------ (b) solve vs value iteration
def reference_solution(env_id: str, method: str, beta: float, gamma: float) -> tuple[float, float]:
    """V(start) and the expected episode length of the fixed point of the appendix updates.

    Q(s, a) = Σ p·(scale·r + γ·V(s')) for every state the agent stands in (a start state, or one
    entered by a step that does not end the episode); every other Q row stays 0. No step is
    masked. V = max Q (hard) or log Σ exp Q (soft); the policy is np.argmax or softmax(Q).
    """
    base = gym.make(env_id).unwrapped
    n_s, n_a = base.observation_space.n, base.action_space.n
    start = np.asarray(base.initial_state_distrib, dtype=float)
    stood_in = start > 0
    for s in range(n_s):
        for a in range(n_a):
            for p, s2, _, done in base.P[s][a]:
                if p > 0 and not done:
                    stood_in[s2] = True
    scale = 1.0 if method == "hard" else beta
    q = np.zeros((n_s, n_a))
    for _ in range(100_000):
        v = q.max(axis=1) if method == "hard" else np.log(np.exp(q).sum(axis=1))
        new = np.zeros_like(q)
        for s in np.flatnonzero(stood_in):
            for a in range(n_a):
                new[s, a] = sum(p * (scale * r + gamma * v[s2]) for p, s2, r, _ in base.P[s][a])
        change = np.abs(new - q).max()
        q = new
        if change < 1e-12 * max(1.0, np.abs(q).max()):
            break
    if method == "hard":
        pi = np.eye(n_a)[np.argmax(q, axis=1)]
    else:
        pi = np.exp(q - np.log(np.exp(q).sum(axis=1, keepdims=True)))
    moving = np.zeros((n_s, n_s))  # expected steps: visits of the chain until a step ends it
    for s in range(n_s):
        for a in range(n_a):
            for p, s2, _, done in base.P[s][a]:
                if not done:
                    moving[s, s2] += pi[s, a] * p
    visits = np.linalg.solve(np.eye(n_s) - moving.T, start)
    v = q.max(axis=1) if method == "hard" else np.log(np.exp(q).sum(axis=1))
    return float(start @ v), float(visits.sum())


@pytest.mark.parametrize(
    ("env_id", "method", "beta"),
    [
        (ENV, "hard", 1.0),
        (ENV, "soft", 1.0),
        (ENV, "soft", 10.0),
        ("CliffWalkingSlippery-v1", "soft", 10.0),
        ("FrozenLake-v1", "soft", 1.0),
    ],
)
def test_solve_as_printed_matches_an_independent_value_iteration(env_id, method, beta, capsys) -> None:
    args = ["solve", "--env", env_id, "--method", method, "--beta", str(beta), "--gamma", "0.95", "--json"]
    assert main([*args, "--as-printed"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    default = json.loads(capsys.readouterr().out)
    v_start, length = reference_solution(env_id, method, beta, 0.95)
    assert printed["as_printed"] is True and default["as_printed"] is False
    assert printed["v_start"] == pytest.approx(v_start, rel=1e-8, abs=1e-8)
    assert printed["expected_length"] == pytest.approx(length, rel=1e-6)
    if (env_id, method, beta) == (ENV, "soft", 1.0):  # log 4 at the goal shortens the walk a lot
        assert default["expected_length"] > 1.5 * printed["expected_length"]


def test_soft_beta_1_fixed_points_differ_as_the_issue_says(capsys) -> None:
    """The soft-optimal walk at β = 1 is about 3.7 times shorter with log 4 waiting at the goal."""
    runs = {}
    for extra in ([], ["--as-printed"]):
        assert main(["solve", "--method", "soft", "--beta", "1", "--json", *extra]) == 0
        runs[bool(extra)] = json.loads(capsys.readouterr().out)["expected_length"]
    assert runs[True] == pytest.approx(reference_solution(ENV, "soft", 1.0, 0.95)[1], rel=1e-6)
    assert runs[False] > 3 * runs[True]


# ------------------------------------------------------------------ (c) the CLI
def _read_csv(path) -> tuple[str, list[dict]]:
    text = path.read_text()
    return text.splitlines()[0], list(csv.DictReader(io.StringIO(text)))


def test_train_as_printed_writes_the_same_columns(tmp_path, capsys) -> None:
    out, q_out = tmp_path / "ep.csv", tmp_path / "q.csv"
    assert (
        main(["train", "--as-printed", "--episodes", "30", "--seeds", "2", "--out", str(out), "--q-out", str(q_out)])
        == 0
    )
    captured = capsys.readouterr()
    assert "-printed-" in captured.out and captured.err == ""
    header, rows = _read_csv(out)
    assert header == EPISODES_HEADER and len(rows) == 60
    assert {r["truncated"] for r in rows} == {"0"} and {float(r["entropy"]) for r in rows} == {0.0}
    header, rows = _read_csv(q_out)
    assert header == Q_HEADER
    unvisited = [r for r in rows if r["state"] == "47" and r["seed"] == "0"]  # the goal: Q stays 0
    assert [float(r["pi"]) for r in unvisited] == [1.0, 0.0, 0.0, 0.0]  # np.argmax: the first index


def test_train_as_printed_warns_when_the_cap_cuts(tmp_path, capsys) -> None:
    out = tmp_path / "ep.csv"
    assert (
        main(["train", "--as-printed", "--algo", "soft", "--episodes", "3", "--max-steps", "5", "--out", str(out)]) == 0
    )
    err = capsys.readouterr().err.splitlines()
    assert err == [
        (
            "rlinf train: warning: 3 episode(s) hit the step cap of 5 steps and were cut (truncated = 1); "
            "the study's code has no cap"
        )
    ]
    assert {r["truncated"] for r in _read_csv(out)[1]} == {"1"}
    assert main(["train", "--algo", "soft", "--episodes", "3", "--max-steps", "5", "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""  # the default mode caps by design


def test_as_printed_exists_for_q_and_soft_only(tmp_path, capsys) -> None:
    assert main(["train", "--as-printed", "--algo", "sarsa", "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ["rlinf train: error: as-printed exists for the study's algorithms q and soft only, got sarsa"]
    assert not (tmp_path / "x.csv").exists()


def test_sweep_as_printed_writes_the_same_columns(tmp_path, capsys) -> None:
    out = tmp_path / "sweep.csv"
    args = ["sweep", "--betas", "1,10", "--seeds", "2", "--episodes", "40", "--out", str(out)]
    assert main([*args, "--as-printed"]) == 0
    header, printed = _read_csv(out)
    assert header == SWEEP_HEADER and [r["algo"] for r in printed] == ["soft", "soft", "q"]
    assert printed[0]["max_steps"] == "10000000"
    assert main(args) == 0
    default = _read_csv(out)[1]
    assert default[0]["max_steps"] == "10000"
    # the exact soft policy at β = 1 ends about 3.7 times sooner with log 4 at the goal
    assert float(default[0]["exact_length"]) > 3 * float(printed[0]["exact_length"])


def test_presets_command_prints_both_modes_of_the_csv_runs(tmp_path, capsys) -> None:
    """`presets` reports, per agent and mode, what `train` CSVs of the same seeds give."""
    assert main(["presets", "--figure", "3.5", "--seeds", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "Fig. 3.5: mean return of the last 100 episodes, mean +- std over 3 seeds"
    for line, (algo, extra) in zip(
        lines[1:],
        [("q", []), ("soft", ["--beta", "10"]), ("q", ["--as-printed"]), ("soft", ["--beta", "10", "--as-printed"])],
    ):
        out = tmp_path / f"{algo}{len(extra)}.csv"
        assert main(["train", "--algo", algo, *extra, "--seeds", "3", "--out", str(out)]) == 0
        rows = _read_csv(out)[1]
        tails = [
            np.mean([float(r["return"]) for r in rows if r["seed"] == str(s) and int(r["episode"]) >= 900])
            for s in range(3)
        ]
        mean, std = line.split()[-3], line.split()[-1]
        assert (float(mean), float(std)) == (round(float(np.mean(tails)), 2), round(float(np.std(tails)), 2))
        assert ("as printed" in line) == ("--as-printed" in extra)
    capsys.readouterr()


# ------------------------------------------------------------------ (d) the default, unchanged
def _digest(config: TrainConfig) -> str:
    h = train(config).history
    n = h.n
    return hashlib.sha1(
        h.returns[:, :n].tobytes() + h.lengths[:, :n].tobytes() + h.truncated[:, :n].tobytes()
    ).hexdigest()[:16]


def test_default_mode_is_bit_for_bit_what_it_was() -> None:
    """Run ids and training rows measured before as_printed existed (commit 5dfbdb0)."""
    assert TrainConfig().default_run_id() == "q-CliffWalking-v1-s0x1-4b52e25f"
    assert TrainConfig(algo="soft", beta=10.0, seeds=30).default_run_id() == "soft-b10-CliffWalking-v1-s0x30-2fb76b37"
    assert (
        TrainConfig(algo="sarsa", env="FrozenLake-v1", max_steps=50).default_run_id()
        == "sarsa-FrozenLake-v1-s0x1-f8ae90d8"
    )
    before = {
        ("q", 1.0): "25e64757635ffd5f",
        ("sarsa", 1.0): "d59c4f7a0fbeed59",
        ("expected_sarsa", 1.0): "8fe5bf62d52cd8bd",
        ("soft", 1.0): "16da4be251d665c6",
        ("soft", 10.0): "2cfde105a789c24f",
    }
    for (algo, beta), digest in before.items():
        assert _digest(TrainConfig(algo=algo, beta=beta, seeds=3, episodes=200, max_steps=2000)) == digest, algo


def test_as_printed_config_fields() -> None:
    printed = TrainConfig(algo="soft", as_printed=True)
    assert (
        "-printed-" in printed.default_run_id()
        and printed.default_run_id() != TrainConfig(algo="soft").default_run_id()
    )
    assert TrainConfig.from_dict(json.loads(json.dumps(printed.to_dict()))) == printed
    assert TrainConfig.from_dict({"env": ENV, "algo": "q"}).as_printed is False  # stored before the field
    mdp = train(TrainConfig(episodes=1)).mdp
    assert hyper_of(printed, mdp).max_steps == 10_000_000 and hyper_of(printed, mdp).as_printed
    assert hyper_of(TrainConfig(algo="soft"), mdp).max_steps == 10_000
    with pytest.raises(ConfigError, match="q and soft only"):
        TrainConfig(algo="expected_sarsa", as_printed=True).validate()


def test_live_run_stops_and_continues_as_printed(tmp_path) -> None:
    """The dashboard's runs take an as-printed config; the store keeps the field, and a stopped
    run continues as printed, giving the rows of one uninterrupted run."""
    config = TrainConfig(algo="soft", beta=10.0, episodes=300, seeds=2, as_printed=True)
    with RunStore(tmp_path / "runs.sqlite") as store:
        manager = RunManager(store=store)
        live = manager.start(config, run_id="printed", throttle=200)
        deadline = time.monotonic() + 60
        while live.snapshot().episodes_done < 40 and time.monotonic() < deadline:
            time.sleep(0.01)
        live.stop()
        live.join(30)
        assert store.get_run("printed").status == "stopped"
        assert store.get_run("printed").config["as_printed"] is True
        restored = resume.restore_run(store, "printed")
        assert restored.config.as_printed and restored.hyper.as_printed
        assert restored.hyper.max_steps == 10_000_000
        live = manager.continue_run("printed", session=[live.token])
        live.join(60)
        assert store.get_run("printed").status == "done"
        reference = train(config, run_id="printed")
        assert transfer.episodes_csv(store, ["printed"]) == to_csv_text(EPISODE_COLUMNS, reference.episode_table())
