"""Exact solutions from the compiled model: the references the learners are checked against.

Three backups, all with V(terminal) = 0 and discount γ (the study's §3):

    hard       Q(s,a) = Σ_s' p·(r + γ·V(s')),            V = max_a Q        (value iteration)
    soft       Q(s,a) = Σ_s' p·(β·r + γ·V(s')),          V = log Σ_a exp Q  (variational inference)
    posterior  Q(s,a) = log Σ_s' p·exp(β·r + γ·V(s')),   V = log Σ_a exp Q  (exact posterior)

On deterministic dynamics soft and posterior coincide; on stochastic dynamics the posterior
is optimistic: it also "chooses" the dice. ``as_printed`` solves the study's appendix updates
instead: no step is masked and the terminal row of Q stays 0, so V(terminal) = max 0 = 0
(hard) or log Σ exp 0 = log|A| (soft, posterior), and the hard policy is the first-index argmax.
``evaluate`` gives any policy's expected
undiscounted return and episode length as an absorbing Markov chain.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from rlinf.core import dp_steps
from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP
from rlinf.core.policy import entropy

METHODS = dp_steps.METHODS
_MAX_RESIDUAL = 1e-6
"""A chain that ends so rarely that float64 cannot solve it is reported as never ending (None)."""


class SolverError(UserError, ValueError):
    """The backup did not converge (e.g. γ = 1 with a policy that never ends)."""


@dataclass(frozen=True)
class Solution:
    """Fixed point of one backup; soft/posterior values are in β-scaled units."""

    method: str
    beta: float
    gamma: float
    q: np.ndarray
    v: np.ndarray
    pi: np.ndarray
    iterations: int

    def v_start(self, mdp: TabularMDP) -> float:
        return float(mdp.start @ self.v)


@dataclass(frozen=True)
class Evaluation:
    """Expected undiscounted return and length from the start; None if the policy may never end."""

    expected_return: float | None
    expected_length: float | None
    mean_entropy: float
    """Mean entropy (nats) of the policy over states, weighted by expected visits (or uniform)."""


def solve(
    mdp: TabularMDP,
    method: str = "hard",
    *,
    beta: float = 1.0,
    gamma: float = 0.95,
    tol: float = 1e-10,
    max_iter: int = 200_000,
    as_printed: bool = False,
) -> Solution:
    """Iterate the chosen backup to its fixed point (sup-norm change below tol·max(1, |V|)):
    the last of :func:`rlinf.core.dp_steps.sweeps`."""
    tail = deque(
        dp_steps.sweeps(mdp, method, beta=beta, gamma=gamma, tol=tol, max_iter=max_iter, as_printed=as_printed),
        maxlen=1,
    )
    last = tail[0] if tail else None
    if last is not None and last.converged:
        return Solution(method, beta, gamma, last.q, last.v, last.pi, last.index)
    raise SolverError(
        f"{method} backup did not converge in {max_iter} iterations at beta={beta:g}, "
        f"gamma={gamma:g}: values grow without bound; use gamma < 1"
    )


def evaluate(mdp: TabularMDP, pi: np.ndarray) -> Evaluation:
    """Expected return and length of policy ``pi`` from the start distribution, exactly."""
    pi = np.asarray(pi, dtype=np.float64)
    flow = pi[:, :, None] * mdp.prob  # P(a, k | s)
    moving = np.where(mdp.terminated, 0.0, flow)
    n = mdp.n_states
    transition = np.zeros((n, n))
    np.add.at(
        transition,
        (np.arange(n)[:, None, None].repeat(mdp.n_actions, 1).repeat(mdp.prob.shape[2], 2), mdp.next_state),
        moving,
    )
    step_reward = np.sum(flow * mdp.reward, axis=(1, 2))
    reach = _reachable(transition, mdp.start > 0)
    ends = _can_end(transition, np.sum(np.where(mdp.terminated, flow, 0.0), axis=(1, 2)) > 0)
    ent = entropy(pi)
    if np.any(reach & ~ends):
        weights = reach / reach.sum()
        return Evaluation(None, None, float(weights @ ent))
    idx = np.flatnonzero(reach)
    exits = np.sum(np.where(mdp.terminated, flow, 0.0), axis=(1, 2))
    visits = expected_visits(transition[np.ix_(idx, idx)], exits[idx], mdp.start[idx])
    return Evaluation(
        expected_return=math.fsum(visits * step_reward[idx]),
        expected_length=math.fsum(visits),
        mean_entropy=math.fsum(visits * ent[idx]) / math.fsum(visits),
    )


def expected_visits(inner: np.ndarray, exits: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Expected visits v = start·(I − inner)⁻¹ of each transient state of an absorbing chain, by
    state elimination without subtraction (Grassmann, Taksar and Heyman's GTH form).

    ``inner[i, j]`` moves from i to j, ``exits[i]`` ends the episode from i (each row sums to 1
    with its exit). Every step adds non-negative numbers and each pivot is the exit plus the
    remaining outflow, never ``1 − inner[k, k]``: the visits keep full relative precision however
    rarely the chain ends (a soft agent at β = 0.1 finishes once in 10¹² steps, where a
    pivoted LU loses 6 digits and the digits it keeps vary with the CPU's BLAS kernels). Sums
    are ``math.fsum`` (correctly rounded), so the result is the same on every CPU.
    """
    q, e, s = inner.astype(np.float64), exits.astype(np.float64), start.astype(np.float64)
    n = len(e)
    pivots, columns, starts = np.empty(n), [], np.empty(n)
    for k in range(n):
        pivots[k] = e[k] + math.fsum(q[k, k + 1 :])
        starts[k] = s[k]
        share = q[k, k + 1 :] / pivots[k]  # where a visit of k goes next, among the states left
        column = q[k + 1 :, k]
        columns.append(column.copy())
        q[k + 1 :, k + 1 :] += np.outer(column, share)
        s[k + 1 :] += s[k] * share
        e[k + 1 :] += column * (e[k] / pivots[k])
    visits = np.empty(n)
    for k in range(n - 1, -1, -1):
        visits[k] = (starts[k] + math.fsum(visits[k + 1 :] * columns[k])) / pivots[k]
    return visits


@dataclass(frozen=True)
class CappedEvaluation:
    """Expected undiscounted return and length from the start of episodes cut after ``cap``
    steps, as training cuts them, and the probability that an episode is cut."""

    cap: int
    expected_return: float
    expected_length: float
    p_cut: float


MAX_CAPPED_STEPS = 100_000
"""Longest cap :func:`evaluate_capped` steps through (one pass of the state distribution a step:
about 0.5 s for the cliff's 48 states, 1 s for Taxi's 500)."""


def evaluate_capped(mdp: TabularMDP, pi: np.ndarray, cap: int) -> CappedEvaluation:
    """:func:`evaluate` for episodes cut after ``cap`` steps: the state distribution of the
    episodes still going is pushed forward one step at a time (exact, no sampling); it stops
    early once no probability is left. ``cap`` is at most :data:`MAX_CAPPED_STEPS`."""
    if not 1 <= cap <= MAX_CAPPED_STEPS:
        raise SolverError(f"cap must be in 1..{MAX_CAPPED_STEPS:,}, got {cap}")
    pi = np.asarray(pi, dtype=np.float64)
    flow = (pi[:, :, None] * mdp.prob).reshape(mdp.n_states, -1)  # P(a, k | s), flat over (a, k)
    moving = np.where(mdp.terminated.reshape(mdp.n_states, -1), 0.0, flow)
    step_reward = np.sum(flow * mdp.reward.reshape(mdp.n_states, -1), axis=1)
    targets = mdp.next_state.reshape(mdp.n_states, -1).ravel()
    going = np.asarray(mdp.start, dtype=np.float64).copy()
    total = length = 0.0
    for _ in range(cap):
        mass = going.sum()
        if mass < 1e-15:
            break
        total += going @ step_reward
        length += mass
        going = np.bincount(targets, weights=(going[:, None] * moving).ravel(), minlength=mdp.n_states)
    return CappedEvaluation(cap, float(total), float(length), float(going.sum()))


def _reachable(transition: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """States reachable with positive probability from ``sources``."""
    seen = sources.copy()
    frontier = sources.copy()
    adjacency = transition > 0
    while frontier.any():
        new = adjacency[frontier].any(axis=0) & ~seen
        seen |= new
        frontier = new
    return seen


def _can_end(transition: np.ndarray, ends_here: np.ndarray) -> np.ndarray:
    """States from which termination has positive probability (then it has probability 1)."""
    return _reachable(transition.T, ends_here)


def soft_policy_value(
    mdp: TabularMDP,
    pi: np.ndarray,
    *,
    beta: float,
    gamma: float,
    entropy_bonus: bool = True,
    terminal_value: float = 0.0,
) -> np.ndarray:
    """float[S]: what policy ``pi`` actually achieves of the soft objective under the true dynamics,

        V(s) = Σ_a π(a|s) [−log π(a|s) + Σ_s' p·(β·r + γ·V(s'))],   V(terminal) = terminal_value,

    in β-scaled units like ``solve``'s soft values (so the soft solution's own policy gives back
    its V exactly, and the posterior's shows how much of its promise it keeps). With
    ``entropy_bonus=False`` it is the plain discounted value β·E[Σ γ^t r]. A linear solve; a
    policy that never ends at γ = 1 has no finite value: SolverError.
    """
    pi = np.asarray(pi, dtype=np.float64)
    n = mdp.n_states
    flow = pi[:, :, None] * mdp.prob  # P(a, k | s)
    live = np.where(mdp.terminated, 0.0, flow)
    transition = np.zeros((n, n))
    rows = np.broadcast_to(np.arange(n)[:, None, None], mdp.next_state.shape)
    np.add.at(transition, (rows, mdp.next_state), live)
    gain = np.sum(flow * (beta * mdp.reward), axis=(1, 2))
    gain += gamma * terminal_value * np.sum(np.where(mdp.terminated, flow, 0.0), axis=(1, 2))
    if entropy_bonus:
        gain += entropy(pi)
    transition[mdp.terminal] = 0.0
    gain[mdp.terminal] = terminal_value
    system = np.eye(n) - gamma * transition
    try:
        v = np.linalg.solve(system, gain)
    except np.linalg.LinAlgError:
        v = np.full(n, np.nan)
    if not (np.all(np.isfinite(v)) and np.abs(system @ v - gain).max() < _MAX_RESIDUAL * max(1.0, np.abs(v).max())):
        raise SolverError(f"the policy's soft value is not finite at gamma={gamma:g}: it may never end; use gamma < 1")
    return v
