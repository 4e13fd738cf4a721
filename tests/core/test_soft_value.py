"""Soft policy evaluation: what a policy achieves of the soft objective under the true dynamics,
checked against a loop-by-loop evaluation over gymnasium's own ``P`` table, and the
``solve --json`` field ``policy_soft_value``."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from rlinf.core.exact import SolverError, soft_policy_value, solve
from rlinf.study.inference import compare
from tests.cli_in_process import rlinf


def reference_soft_value(
    env_id: str, pi: np.ndarray, beta: float, gamma: float, entropy: bool = True, v_goal: float = 0.0
) -> float:
    """V(start) by iterating V(s) = Σ_a π[−log π + Σ p (β r + γ V(s'))] over env.P, with V(s') =
    v_goal after a terminating step (0: the textbook; log 4: the study's code)."""
    env = gym.make(env_id).unwrapped
    n_s, n_a = env.observation_space.n, env.action_space.n
    v = np.zeros(n_s)
    for _ in range(5000):
        new = np.zeros(n_s)
        for s in range(n_s):
            for a in range(n_a):
                p_a = pi[s, a]
                if p_a == 0.0:
                    continue
                q = 0.0
                for p, s2, r, done in env.P[s][a]:
                    q += p * (beta * r + gamma * (v_goal if done else v[s2]))
                new[s] += p_a * (q - (math.log(p_a) if entropy else 0.0))
        if np.max(np.abs(new - v)) < 1e-11:
            v = new
            break
        v = new
    start = int(np.argmax(env.initial_state_distrib))
    return float(v[start])


def random_policy(n_s: int, n_a: int, seed: int) -> np.ndarray:
    pi = np.random.default_rng(seed).random((n_s, n_a)) + 0.1
    return pi / pi.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("env_id", ["CliffWalking-v1", "CliffWalkingSlippery-v1"])
def test_soft_value_of_a_random_policy_matches_the_loop_reference(env_id, cliff_mdp, slippery_mdp):
    mdp = cliff_mdp if env_id == "CliffWalking-v1" else slippery_mdp
    pi = random_policy(mdp.n_states, mdp.n_actions, 3)
    got = mdp.start @ soft_policy_value(mdp, pi, beta=0.5, gamma=0.9)
    assert got == pytest.approx(reference_soft_value(env_id, pi, 0.5, 0.9), rel=1e-8)
    plain = mdp.start @ soft_policy_value(mdp, pi, beta=0.5, gamma=0.9, entropy_bonus=False)
    assert plain == pytest.approx(reference_soft_value(env_id, pi, 0.5, 0.9, entropy=False), rel=1e-8)


def test_the_variational_policy_keeps_its_promise_and_the_posterior_does_not(slippery_mdp):
    res = {r.method: r for r in compare(slippery_mdp, beta=10.0, gamma=0.95, n_rollouts=10)}
    soft, post = res["soft"], res["posterior"]
    ref_soft = reference_soft_value("CliffWalkingSlippery-v1", soft.solution.pi, 10.0, 0.95) / 10.0
    ref_post = reference_soft_value("CliffWalkingSlippery-v1", post.solution.pi, 10.0, 0.95) / 10.0
    assert soft.policy_soft_value_reward == pytest.approx(ref_soft, rel=1e-7)
    assert soft.policy_soft_value_reward == pytest.approx(soft.v_start_reward, rel=1e-6)  # delivers what it promises
    assert post.policy_soft_value_reward == pytest.approx(ref_post, rel=1e-7)
    assert (
        post.policy_soft_value_reward < soft.policy_soft_value_reward < post.v_start_reward
    )  # promises far more than it delivers


def test_deterministic_dynamics_posterior_and_soft_achieve_the_same(cliff_mdp):
    res = {r.method: r for r in compare(cliff_mdp, beta=10.0, gamma=0.95, n_rollouts=10)}
    assert res["posterior"].policy_soft_value_reward == pytest.approx(res["soft"].policy_soft_value_reward, rel=1e-9)
    assert res["posterior"].policy_soft_value_reward == pytest.approx(res["posterior"].v_start_reward, rel=1e-6)


def test_a_policy_that_never_ends_has_no_undiscounted_soft_value(cliff_mdp):
    pi = np.zeros((cliff_mdp.n_states, cliff_mdp.n_actions))
    pi[:, 0] = 1.0  # always up: never reaches the goal
    with pytest.raises(SolverError, match="never end"):
        soft_policy_value(cliff_mdp, pi, beta=1.0, gamma=1.0)


def solve_json(tmp_path, *args: str) -> dict:
    proc = rlinf(tmp_path, "solve", *args, "--json")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_solve_json_reports_policy_soft_value_in_the_units_of_v_start(tmp_path, slippery_mdp):
    post = solve_json(tmp_path, "--env", "CliffWalkingSlippery-v1", "--method", "posterior", "--beta", "10")
    pi = solve(slippery_mdp, "posterior", beta=10.0, gamma=0.95).pi
    assert post["policy_soft_value"] == pytest.approx(
        reference_soft_value("CliffWalkingSlippery-v1", pi, 10.0, 0.95), rel=1e-7
    )
    assert post["policy_soft_value"] < post["v_start"]
    soft = solve_json(tmp_path, "--env", "CliffWalkingSlippery-v1", "--method", "soft", "--beta", "10")
    assert soft["policy_soft_value"] == pytest.approx(soft["v_start"], rel=1e-6)  # both β-scaled
    hard = solve_json(tmp_path, "--env", "CliffWalking-v1", "--method", "hard", "--beta", "3")
    assert hard["policy_soft_value"] == pytest.approx(hard["v_start"], rel=1e-9)  # reward units, no ties


def test_solve_json_says_its_units_and_gives_every_method_in_reward_units(tmp_path, slippery_mdp):
    """``units`` names the scale of ``v_start``/``policy_soft_value``; the ``*_reward`` fields are the
    same numbers in reward units for every method, recomputed here by the reference evaluation."""
    for method, units, beta in (
        ("hard", "reward", 3.0),
        ("soft", "beta*reward", 10.0),
        ("posterior", "beta*reward", 10.0),
    ):
        out = solve_json(tmp_path, "--env", "CliffWalkingSlippery-v1", "--method", method, "--beta", str(beta))
        assert out["units"] == units
        scale = 1.0 if method == "hard" else beta
        assert out["v_start_reward"] == pytest.approx(out["v_start"] / scale, rel=1e-12)
        pi = solve(slippery_mdp, method, beta=beta, gamma=0.95).pi
        delivered = reference_soft_value("CliffWalkingSlippery-v1", pi, beta, 0.95) / beta  # β-scaled -> reward
        assert out["policy_soft_value_reward"] == pytest.approx(delivered, rel=1e-7)


def test_solve_as_printed_reports_what_its_policy_achieves_with_the_studys_terminal_value(tmp_path, cliff_mdp):
    soft = solve_json(tmp_path, "--method", "soft", "--beta", "2", "--as-printed")
    pi = solve(cliff_mdp, "soft", beta=2.0, gamma=0.95, as_printed=True).pi
    want = reference_soft_value("CliffWalking-v1", pi, 2.0, 0.95, v_goal=math.log(4))
    assert soft["policy_soft_value"] == pytest.approx(want, rel=1e-7)
    assert soft["policy_soft_value"] == pytest.approx(soft["v_start"], rel=1e-6)
