"""A batch of policies as Markov chains on one world, evaluated exactly (linear algebra, no sampling).

A policy π on a world gives the sub-stochastic matrix P[s, s'] of the steps that do not end the
episode and the expected reward r[s] of the step taken in s. From a start distribution μ:

    discounted   E[Σ_t γ^t r_t] = μ·(I − γP)⁻¹·r          always finite for γ < 1, even for a policy
                                                          that never reaches the goal
    occupancy    d = μ·(I − γP)⁻¹, normalised to sum 1     where the policy spends its (discounted) time
    capped       E[Σ_{t<T} r_t] = μ·(Σ_{t<T} Pᵗ)·r         the undiscounted return of an episode cut after
                                                          T steps, as training cuts them, by repeated
                                                          squaring (log₂ T matrix products, exact)

Everything is batched over a leading policy axis, so one world's many agents and seeds cost one
stacked solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlinf.core.errors import BadValue
from rlinf.core.mdp import TabularMDP


@dataclass(frozen=True)
class Chains:
    """The chains of B policies on one world: ``step`` float[B, S, S], ``reward`` float[B, S]."""

    step: np.ndarray
    reward: np.ndarray


def chains(mdp: TabularMDP, pi: np.ndarray) -> Chains:
    """The Markov chains of policies ``pi`` (float[B, S, A]) on ``mdp``; rows of terminal states are 0."""
    pi = np.asarray(pi, dtype=np.float64)
    n_b, n_s = pi.shape[0], mdp.n_states
    flow = pi[:, :, :, None] * mdp.prob[None]  # [B, S, A, K]
    reward = np.sum(flow * mdp.reward[None], axis=(2, 3))
    live = np.where(mdp.terminated[None], 0.0, flow).reshape(n_b, n_s, -1)
    targets = mdp.next_state.reshape(n_s, -1)
    step = np.zeros((n_b, n_s, n_s))
    rows = np.broadcast_to(np.arange(n_s)[:, None], targets.shape)
    for b in range(n_b):  # np.add.at over a batch axis is slower than this short loop
        np.add.at(step[b], (rows, targets), live[b])
    step[:, mdp.terminal] = 0.0
    reward[:, mdp.terminal] = 0.0
    return Chains(step, reward)


def discounted(c: Chains, start: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(float[B] discounted expected return from ``start``, float[B, S] normalised discounted occupancy)."""
    if not 0.0 <= gamma < 1.0:
        raise BadValue(f"a discounted evaluation needs gamma in [0, 1), got {gamma}")
    n_b, n_s, _ = c.step.shape
    system = np.eye(n_s)[None] - gamma * c.step
    mu = np.broadcast_to(np.asarray(start, dtype=np.float64), (n_b, n_s))
    occupancy = np.linalg.solve(np.transpose(system, (0, 2, 1)), mu[:, :, None])[:, :, 0]
    value = np.einsum("bs,bs->b", occupancy, c.reward)
    return value, occupancy / occupancy.sum(axis=1, keepdims=True)


def capped(c: Chains, start: np.ndarray, cap: int) -> tuple[np.ndarray, np.ndarray]:
    """(float[B] undiscounted expected return of episodes cut after ``cap`` steps, float[B]
    probability that an episode is cut): S_{m+n}·r = S_m·r + Pᵐ·S_n·r over the bits of ``cap``."""
    if cap < 1:
        raise BadValue(f"cap must be at least 1, got {cap}")
    n_b, n_s, _ = c.step.shape
    power = c.step.copy()  # P^(2^k)
    window = c.reward.copy()  # S_(2^k)·r, S_n = Σ_{t<n} P^t
    going = np.broadcast_to(np.asarray(start, dtype=np.float64), (n_b, n_s)).copy()  # μ·P^m
    total = np.zeros(n_b)
    bits = cap
    while True:
        if bits & 1:
            total += np.einsum("bs,bs->b", going, window)
            going = np.einsum("bs,bst->bt", going, power)
        bits >>= 1
        if not bits:
            break
        window = window + np.einsum("bst,bt->bs", power, window)
        power = power @ power
    return total, going.sum(axis=1)


def policy_iteration(
    mdp: TabularMDP, gamma: float, pi: np.ndarray, max_rounds: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """(V*, the greedy policy with ties split) by policy iteration from the proper policy ``pi``
    (float[S, A]): each round one linear solve, so it is exact where value iteration stops at a
    tolerance, and far faster when γ is near 1. An action replaces the current one only if it is
    better by more than a rounding error. ValueError if a round's policy never ends at γ = 1."""
    n_s = mdp.n_states
    current = np.asarray(pi, dtype=np.float64).argmax(axis=1)
    for _ in range(max_rounds):
        c = chains(mdp, np.eye(mdp.n_actions)[current][None])
        system = np.eye(n_s) - gamma * c.step[0]
        try:
            v = np.linalg.solve(system, c.reward[0])
        except np.linalg.LinAlgError:
            v = np.full(n_s, np.nan)
        if not np.all(np.isfinite(v)) or np.abs(system @ v - c.reward[0]).max() > 1e-6 * max(1.0, np.abs(v).max()):
            raise BadValue("policy iteration met a policy that never ends: start from a proper policy")
        q = np.sum(mdp.prob * (mdp.reward + gamma * np.where(mdp.terminated, 0.0, v[mdp.next_state])), axis=2)
        slack = 1e-9 * max(1.0, np.abs(q).max())
        held = q[np.arange(n_s), current]
        better = q.max(axis=1) > held + slack
        if not better.any():
            best = q >= q.max(axis=1, keepdims=True) - slack
            best[mdp.terminal] = True
            return v, best / best.sum(axis=1, keepdims=True)
        current = np.where(better, q.argmax(axis=1), current)
    raise ValueError(f"policy iteration did not settle in {max_rounds} rounds")
