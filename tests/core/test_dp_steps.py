"""The solvers sweep by sweep: the iterator ends on solve's fixed point, and its first sweeps are
those of a value iteration written here from gymnasium's own P table."""

from __future__ import annotations

import csv
import io
import json
import math

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.dp_steps import METHODS, record, sweeps, trace_table
from rlinf.core.exact import solve
from rlinf.core.mdp import compile_env
from tests.cli_in_process import rlinf


def reference_sweeps(env_id: str, method: str, beta: float, gamma: float, n: int) -> list[np.ndarray]:
    """n sweeps from V = 0 over env.unwrapped.P, one state, action and outcome at a time.

    A terminating step adds no future value; states only a terminating step enters keep V = 0.
    """
    env = gym.make(env_id)
    table, n_s, n_a = env.unwrapped.P, env.observation_space.n, env.action_space.n
    entered = {s2: done for s in range(n_s) for a in range(n_a) for p, s2, _, done in table[s][a] if p > 0 and done}
    entered_live = {s2 for s in range(n_s) for a in range(n_a) for p, s2, _, done in table[s][a] if p > 0 and not done}
    start = env.unwrapped.initial_state_distrib
    terminal = {s for s in entered if s not in entered_live and start[s] == 0}
    scale = 1.0 if method == "hard" else beta
    v, out = [0.0] * n_s, []
    for _ in range(n):
        new = []
        for s in range(n_s):
            q = []
            for a in range(n_a):
                outcomes = [
                    (p, scale * r + (0.0 if done else gamma * v[s2])) for p, s2, r, done in table[s][a] if p > 0
                ]
                if method == "posterior":
                    q.append(math.log(sum(p * math.exp(x) for p, x in outcomes)))
                else:
                    q.append(sum(p * x for p, x in outcomes))
            if s in terminal:
                new.append(0.0)
            elif method == "hard":
                new.append(max(q))
            else:
                top = max(q)
                new.append(top + math.log(sum(math.exp(x - top) for x in q)))
        v = new
        out.append(np.array(v))
    return out


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("env_id", ["CliffWalkingSlippery-v1", "FrozenLake-v1"])
def test_first_sweeps_equal_an_independent_value_iteration(env_id, method):
    mdp = compile_env(env_id)
    expected = reference_sweeps(env_id, method, beta=3.0, gamma=0.9, n=6)
    got = [s for _, s in zip(range(6), sweeps(mdp, method, beta=3.0, gamma=0.9))]
    assert [s.index for s in got] == [1, 2, 3, 4, 5, 6]
    previous = np.zeros(mdp.n_states)
    for sweep, v in zip(got, expected):
        np.testing.assert_allclose(sweep.v, v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sweep.delta, np.abs(v - previous), rtol=1e-12, atol=1e-12)
        assert sweep.residual == pytest.approx(np.abs(v - previous).max(), rel=1e-12, abs=1e-12)
        previous = v
    assert not any(s.converged for s in got)


@pytest.mark.parametrize("as_printed", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_the_last_sweep_is_solves_fixed_point(slippery_mdp, method, as_printed):
    sol = solve(slippery_mdp, method, beta=10.0, gamma=0.95, as_printed=as_printed)
    items = list(sweeps(slippery_mdp, method, beta=10.0, gamma=0.95, as_printed=as_printed))
    last = items[-1]
    assert last.converged and not any(s.converged for s in items[:-1])
    assert last.index == len(items) == sol.iterations
    np.testing.assert_array_equal(last.v, sol.v)
    np.testing.assert_array_equal(last.q, sol.q)
    np.testing.assert_array_equal(last.pi, sol.pi)


def test_soft_and_posterior_differ_only_where_the_dice_do(cliff_mdp, slippery_mdp):
    for mdp, same in ((cliff_mdp, True), (slippery_mdp, False)):
        soft = list(sweeps(mdp, "soft", beta=10.0, gamma=0.95))
        post = list(sweeps(mdp, "posterior", beta=10.0, gamma=0.95))
        assert np.allclose(soft[2].v, post[2].v, atol=1e-9) == same
    # the posterior is optimistic from the first sweep that sees a slip on
    soft = list(sweeps(slippery_mdp, "soft", beta=10.0, gamma=0.95))
    post = list(sweeps(slippery_mdp, "posterior", beta=10.0, gamma=0.95))
    assert np.all(post[1].v >= soft[1].v - 1e-12) and np.any(post[1].v > soft[1].v + 1e-6)


def test_a_sweep_cap_or_an_overflow_ends_without_convergence(cliff_mdp):
    capped = list(sweeps(cliff_mdp, "hard", gamma=0.95, max_iter=5))
    assert len(capped) == 5 and not capped[-1].converged
    # gamma = 1 at beta = 1: the entropy bonus (log 4 > 1 step cost) makes V grow without bound
    grown = list(sweeps(cliff_mdp, "soft", beta=1.0, gamma=1.0, max_iter=2000))
    assert len(grown) == 2000 and not grown[-1].converged
    assert grown[-1].v[36] > grown[-2].v[36] > grown[-3].v[36]
    # an overflow stops the sweeps at once: that sweep is yielded, not converged
    with np.errstate(all="ignore"):
        blown = list(sweeps(cliff_mdp, "soft", beta=1e308, gamma=0.9))
    assert len(blown) < 5 and not np.isfinite(blown[-1].residual) and not blown[-1].converged


@pytest.mark.parametrize("bad", [dict(method="greedy"), dict(beta=0.0), dict(gamma=1.5)])
def test_bad_arguments_raise_at_once(cliff_mdp, bad):
    args = dict(method="soft", beta=1.0, gamma=0.9) | bad
    with pytest.raises(ValueError):
        sweeps(cliff_mdp, args.pop("method"), **args)  # no next(): the call itself refuses


def test_record_keeps_every_sweep_in_reward_units(slippery_mdp):
    rec = record(slippery_mdp, "posterior", beta=10.0, gamma=0.95, max_sweeps=5000)
    sol = solve(slippery_mdp, "posterior", beta=10.0, gamma=0.95)
    assert rec.converged and rec.n_sweeps == sol.iterations
    assert not rec.v[0].any() and not rec.pi[0].any() and not rec.delta[0].any()
    np.testing.assert_array_equal(rec.v[-1], sol.v / 10.0)
    np.testing.assert_allclose(rec.residuals, np.abs(np.diff(rec.v, axis=0)).max(axis=1), rtol=1e-9, atol=1e-12)
    k = rec.sweeps_to(1e-6)
    assert rec.residuals[k - 1] <= 1e-6 < rec.residuals[k - 2]
    assert rec.sweeps_to(0.0) is None
    assert not rec.v.flags.writeable
    first = rec.changed_most(1)  # every live cell pays one step: the largest change is 1 (reward units)
    assert rec.residuals[0] == pytest.approx(1.0) and len(first) > 30
    late = rec.changed_most(rec.n_sweeps)
    assert np.all(rec.delta[-1][late] >= 0.5 * rec.residuals[-1])
    live = ~slippery_mdp.terminal & ~slippery_mdp.grid.unreachable
    standing = rec.changed_most(rec.n_sweeps, live)
    assert standing.size and live[standing].all()
    assert np.all(rec.delta[-1][standing] >= 0.5 * rec.delta[-1][live].max())


def test_record_stops_at_the_cap(cliff_mdp):
    rec = record(cliff_mdp, "soft", beta=1.0, gamma=0.99, max_sweeps=40)
    assert rec.n_sweeps == 40 and not rec.converged and rec.v.shape == (41, 48)


def test_trace_table_has_one_row_per_sweep_and_state(cliff_mdp):
    items = list(sweeps(cliff_mdp, "hard", gamma=0.9))
    table = trace_table(cliff_mdp, items)
    assert list(table) == ["method", "sweep", "state", "row", "col", "v", "delta"]
    assert len(table["v"]) == len(items) * 48
    at = (table["sweep"] == 3) & (table["state"] == 36)
    assert table["row"][at][0] == 3 and table["col"][at][0] == 0 and table["v"][at][0] == items[2].v[36]


# -- solve --trace, as a user runs it in a scratch directory (called in this process: tests/cli_in_process.py) --

TRACE_HEADER = "method,sweep,state,row,col,v,delta"


@pytest.mark.parametrize("method", METHODS)
def test_solve_trace_writes_every_sweep_of_an_independent_value_iteration(tmp_path, slippery_mdp, method):
    proc = rlinf(
        tmp_path,
        "solve",
        "--env",
        "CliffWalkingSlippery-v1",
        "--method",
        method,
        "--beta",
        "3",
        "--gamma",
        "0.9",
        "--json",
        "--trace",
        "trace.csv",
    )
    assert proc.returncode == 0, proc.stderr
    iterations = json.loads(proc.stdout)["iterations"]
    text = (tmp_path / "trace.csv").read_text(encoding="utf-8")
    assert text.splitlines()[0] == TRACE_HEADER
    table = list(csv.DictReader(io.StringIO(text)))
    assert len(table) == (iterations + 1) * 48
    assert [(int(r["sweep"]), int(r["state"])) for r in table] == [
        (k, s) for k in range(iterations + 1) for s in range(48)
    ]
    assert {r["method"] for r in table} == {method}
    assert all(divmod(int(r["state"]), 12) == (int(r["row"]), int(r["col"])) for r in table)
    expected = reference_sweeps("CliffWalkingSlippery-v1", method, beta=3.0, gamma=0.9, n=iterations)
    v = np.array([float(r["v"]) for r in table]).reshape(iterations + 1, 48)
    delta = np.array([float(r["delta"]) for r in table]).reshape(iterations + 1, 48)
    np.testing.assert_allclose(v, np.stack([np.zeros(48), *expected]), rtol=1e-9, atol=1e-9)  # sweep 0: V_0 = 0
    np.testing.assert_allclose(
        delta, np.abs(np.diff(np.stack([np.zeros(48), np.zeros(48), *expected]), axis=0)), rtol=1e-9, atol=1e-9
    )
    np.testing.assert_allclose(v[-1], solve(slippery_mdp, method, beta=3.0, gamma=0.9).v, rtol=0, atol=0)


@pytest.mark.parametrize("method", ["soft", "posterior"])
def test_the_as_printed_trace_holds_the_goal_at_log_4_from_sweep_0(tmp_path, method):
    """As printed the goal's Q row is never updated, so V(goal) = log Σ exp 0 = ln 4 at every sweep,
    sweep 0 included; sweep 1 is one backup of that V_0 with nothing masked, recomputed here over P."""
    proc = rlinf(tmp_path, "solve", "--method", method, "--beta", "2", "--as-printed", "--trace", "t.csv")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(io.StringIO((tmp_path / "t.csv").read_text(encoding="utf-8"))))
    v = {(int(r["sweep"]), int(r["state"])): float(r["v"]) for r in rows}
    delta = {(int(r["sweep"]), int(r["state"])): float(r["delta"]) for r in rows}
    sweeps_done = max(k for k, _ in v)
    assert all(v[(k, 47)] == pytest.approx(math.log(4), abs=1e-12) for k in range(sweeps_done + 1))
    assert all(delta[(k, 47)] == 0.0 for k in range(sweeps_done + 1))
    assert all(v[(0, s)] == 0.0 for s in range(47))
    table = gym.make("CliffWalking-v1").unwrapped.P
    v0 = [0.0] * 47 + [math.log(4)]
    for s in range(47):
        q = []
        for a in range(4):
            outcomes = [(p, 2.0 * r + 0.95 * v0[s2]) for p, s2, r, _ in table[s][a] if p > 0]  # no terminal mask
            if method == "posterior":
                q.append(math.log(sum(p * math.exp(x) for p, x in outcomes)))
            else:
                q.append(sum(p * x for p, x in outcomes))
        top = max(q)
        assert v[(1, s)] == pytest.approx(top + math.log(sum(math.exp(x - top) for x in q)), rel=1e-12, abs=1e-12)


def test_solve_trace_to_a_bad_path_exits_2_and_writes_nothing(tmp_path):
    proc = rlinf(tmp_path, "solve", "--trace", str(tmp_path / "missing" / "trace.csv"))
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("rlinf solve: error: ") and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "missing").exists()
