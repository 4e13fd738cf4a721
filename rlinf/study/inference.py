"""Exact vs variational inference: the three exact policies of one world, valued and played.

``hard`` is value iteration; ``soft`` is soft value iteration, the variational answer (the best
policy under the real dynamics); ``posterior`` is the exact posterior p(a|s, O=1), whose
backup also "chooses" the outcome of the dice. Under stochastic dynamics the posterior is
optimistic: its V(start) promises more than its policy delivers. ``compare`` puts the promise
(V(start), in reward units) beside what the policy achieves of that same objective under the
true dynamics (``policy_soft_value_reward``: soft policy evaluation, same β, γ and units), and beside
what happens (expected return, and sampled rollouts).

The posterior backup keeps γ inside the exponent: Q(s,a) = log Σ_s' p·exp(β·r + γ·V(s')), so
on deterministic dynamics it is exactly the soft backup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.errors import BadValue
from rlinf.core.exact import METHODS, Evaluation, Solution, evaluate, soft_policy_value, solve
from rlinf.core.mdp import TabularMDP
from rlinf.core.rollout import sample_rows


@dataclass(frozen=True)
class RolloutSummary:
    """Episodes sampled from a policy, cut at ``max_steps``."""

    n: int
    max_steps: int
    success_rate: float
    """Fraction that terminated (reached a goal, or a terminal hole) within ``max_steps``."""
    mean_return: float
    """Mean undiscounted return, cut episodes included as cut."""
    mean_length: float


@dataclass(frozen=True)
class MethodResult:
    """One exact policy: its solution, its promise and its outcome."""

    method: str
    solution: Solution
    v_start_reward: float
    """V(start) in reward units (soft and posterior values divided by β)."""
    policy_soft_value_reward: float
    """What the policy achieves of the soft objective at β under the true dynamics, from the
    start, in reward units: E[Σ γ^t (r + H(π(·|s_t))/β)]. Soft: equal to ``v_start_reward``. Both
    names are ``solve --json``'s reward-unit fields."""
    evaluation: Evaluation
    rollouts: RolloutSummary


def compare(
    mdp: TabularMDP,
    *,
    beta: float,
    gamma: float,
    n_rollouts: int = 200,
    max_steps: int = 500,
    seed: int = 0,
    methods: tuple[str, ...] = METHODS,
) -> list[MethodResult]:
    """Solve ``mdp`` with each method, evaluate its policy exactly and sample rollouts of it."""
    results = []
    for method in methods:
        sol = solve(mdp, method, beta=beta, gamma=gamma)
        scale = 1.0 if method == "hard" else beta
        results.append(
            MethodResult(
                method=method,
                solution=sol,
                v_start_reward=sol.v_start(mdp) / scale,
                policy_soft_value_reward=float(mdp.start @ soft_policy_value(mdp, sol.pi, beta=beta, gamma=gamma))
                / beta,
                evaluation=evaluate(mdp, sol.pi),
                rollouts=sample_rollouts(mdp, sol.pi, n_rollouts, seed=seed, max_steps=max_steps),
            )
        )
    return results


def promise_gap(result: MethodResult) -> float:
    """V(start) minus the soft value the policy achieves (reward units): 0 when a method's policy
    delivers what its value promises (soft, and the posterior on deterministic dynamics)."""
    return result.v_start_reward - result.policy_soft_value_reward


def promise_kept(result: MethodResult, rel: float = 1e-6) -> bool:
    """Whether the policy achieves its V(start) up to the solver's tolerance."""
    return abs(promise_gap(result)) <= rel * max(1.0, abs(result.v_start_reward))


def sample_rollouts(mdp: TabularMDP, pi: np.ndarray, n: int, *, seed: int = 0, max_steps: int = 500) -> RolloutSummary:
    """``n`` episodes of ``pi`` played side by side: one vectorised step for all of them at a time."""
    if n < 1 or max_steps < 1:
        raise BadValue(f"need n >= 1 rollouts and max_steps >= 1, got n={n}, max_steps={max_steps}")
    rng = np.random.default_rng(seed)
    pi_cum = np.cumsum(np.asarray(pi, dtype=np.float64), axis=1)
    pi_cum /= pi_cum[:, -1:]
    prob_cum = mdp.prob_cumulative
    state = np.minimum(np.searchsorted(mdp.start_cumulative, rng.random(n), side="right"), mdp.n_states - 1)
    total = np.zeros(n)
    length = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    for _ in range(max_steps):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        s = state[live]
        a = sample_rows(pi_cum[s], rng)
        k = sample_rows(prob_cum[s, a], rng)
        total[live] += mdp.reward[s, a, k]
        length[live] += 1
        done[live] = mdp.terminated[s, a, k]
        state[live] = mdp.next_state[s, a, k]
    return RolloutSummary(n, max_steps, float(done.mean()), float(total.mean()), float(length.mean()))
