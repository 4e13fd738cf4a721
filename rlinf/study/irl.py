"""What did you want? Maximum causal entropy inverse RL (Ziebart et al. 2008, 2010) on a
tabular world: the reward r_θ for which the demonstrations are most likely under the
soft-optimal policy π_θ(a|s) = exp(Q_θ(s,a) − V_θ(s)) (soft value iteration in the loop,
:func:`rlinf.core.exact.solve` at β = 1, V(terminal) = 0, discount γ).

The reward is for the cell a move enters (the world's own rule, :meth:`GridWorldEnv.entered_cells`:
a cliff cell pays −100 though the agent lands back on the start), a linear function of that
cell's features: one-hot (one reward per cell) or the cell's kind (floor, hazard, goal). It is
in the policy's units, nats: a player with reward scale β shows β·r, so compare shapes and
signs with the true reward, not magnitudes. Cells the demonstrations never enter are only held
by the Gaussian prior (``l2``) and drift low: their reward is not identified (:func:`entries`;
``irl --out`` and the picture mark them).

Ascent: the exact gradient of the penalised log-likelihood, ∂ℓ/∂r(c) = Σ_steps [E(s,a)φ_c +
γ·E(s,a)∂V(s')/∂r(c) − ∂V(s)/∂r(c)] with ∂V/∂r the discounted expected entries under π_θ (one
linear solve of size S), along L-BFGS directions with a backtracking line search.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from rlinf.core.demos import Demos
from rlinf.core.envs import GridWorldEnv, layout_spec
from rlinf.core.errors import BadValue
from rlinf.core.exact import solve
from rlinf.core.mdp import TabularMDP
from rlinf.core.policy import logsumexp

FEATURES = ("cells", "kinds")
KINDS = ("floor", "hazard", "goal")
MAX_ITER = 300
"""Most ascent steps (each one or more soft solves)."""
_HISTORY = 10
"""L-BFGS memory."""


@dataclass(frozen=True)
class IrlResult:
    """The recovered reward, the policy it implies, and how well it explains the demonstrations."""

    features: str
    reward: np.ndarray
    """float[S]: the reward (nats) for entering each cell."""
    theta: np.ndarray
    """float[F]: the weight of each feature (= ``reward`` with one-hot cells)."""
    feature_names: tuple[str, ...]
    q: np.ndarray
    """float[S, A]: soft Q of the recovered reward (nats)."""
    pi: np.ndarray
    """float[S, A]: its soft-optimal policy."""
    loglik: float
    """Log-likelihood of the demonstrations' actions under ``pi`` (the prior not included)."""
    n_steps: int
    iterations: int
    converged: bool
    gamma: float
    l2: float

    @property
    def loglik_per_step(self) -> float:
        return self.loglik / self.n_steps


def entered_cells(mdp: TabularMDP) -> np.ndarray:
    """int64[S, A, K]: the cell each outcome enters; the next state where the world is not one
    of the grid worlds rlinf can rebuild (no teleports known there)."""
    try:
        spec = layout_spec(mdp.env_id)
    except ValueError:
        return mdp.next_state
    entered = GridWorldEnv(**spec).entered_cells()
    if entered.shape != mdp.next_state.shape:
        raise ValueError(f"the rebuilt {mdp.env_id} does not match its model: cannot tell the cells entered")
    return entered


def entries(mdp: TabularMDP, demos: Demos) -> np.ndarray:
    """float[S]: how many demonstrated steps entered each cell (a step whose next state several
    outcomes explain is shared among them by their probabilities). The recovered reward of a cell is
    identified only where this is > 0: elsewhere the prior alone holds it."""
    entered = entered_cells(mdp)
    s, a, s2 = (np.asarray(x, dtype=np.int64) for x in (demos.state, demos.action, demos.next_state))
    match = (mdp.next_state[s, a] == s2[:, None]) * mdp.prob[s, a]  # [N, K]
    share = match / np.maximum(match.sum(axis=1, keepdims=True), 1e-300)
    out = np.zeros(mdp.n_states)
    np.add.at(out, entered[s, a].ravel(), share.ravel())
    return out


def feature_matrix(mdp: TabularMDP, features: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """float[S, F]: the features of each cell, and their names."""
    if features == "cells":
        return np.eye(mdp.n_states), tuple(f"cell {s}" for s in range(mdp.n_states))
    if features != "kinds":
        raise BadValue(f"unknown features {features!r}: choose one of {', '.join(FEATURES)}")
    if mdp.grid is None:
        raise BadValue(f"{mdp.env_id} is not a grid world: use features 'cells'")
    kind = np.zeros(mdp.n_states, dtype=np.int64)
    kind[list(mdp.grid.hazards)] = 1
    kind[list(mdp.grid.goals)] = 2
    return np.eye(len(KINDS))[kind], KINDS


def true_cell_reward(mdp: TabularMDP) -> np.ndarray:
    """float[S]: the world's reward for entering each cell (NaN for cells no move enters)."""
    entered = entered_cells(mdp)
    out = np.full(mdp.n_states, np.nan)
    live = mdp.prob > 0
    out[entered[live]] = mdp.reward[live]
    return out


class _Objective:
    """ℓ(θ) − l2/2·|θ|² and its gradient for fixed counts."""

    def __init__(self, mdp: TabularMDP, demos: Demos, features: str, gamma: float, l2: float) -> None:
        self.mdp, self.gamma, self.l2 = mdp, gamma, l2
        self.phi, self.names = feature_matrix(mdp, features)
        self.entered = entered_cells(mdp)
        self.counts = demos.counts(mdp.n_states, mdp.n_actions).astype(np.float64)
        s_count = self.counts.sum(axis=1)
        live = ~mdp.terminated
        flow = self.counts[:, :, None] * mdp.prob  # expected outcomes of the steps taken
        self.entries = np.bincount(self.entered.ravel(), flow.ravel(), mdp.n_states)
        # γ·(expected next states) − (states left): the weights the value gradient is read with
        self.weights = gamma * np.bincount(mdp.next_state.ravel(), (flow * live).ravel(), mdp.n_states) - s_count

    def solve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        reward = (self.phi @ theta)[self.entered]
        q = solve(dataclasses.replace(self.mdp, reward=reward), "soft", beta=1.0, gamma=self.gamma).q
        return q, q - logsumexp(q)[:, None]

    def value(self, theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(objective, its gradient, log π)."""
        q, log_pi = self.solve(theta)
        loglik = float(np.sum(self.counts * log_pi))
        grad_cells = self.entries + self._value_gradient(np.exp(log_pi))
        return loglik - self.l2 / 2 * float(theta @ theta), self.phi.T @ grad_cells - self.l2 * theta, log_pi

    def _value_gradient(self, pi: np.ndarray) -> np.ndarray:
        """weights · ∂V/∂r per cell: ∂V/∂r = (I − γM)⁻¹C, read through one transposed solve."""
        mdp, n = self.mdp, self.mdp.n_states
        flow = pi[:, :, None] * mdp.prob
        flow[mdp.terminal] = 0.0
        rows = np.broadcast_to(np.arange(n)[:, None, None], flow.shape)
        moves = np.zeros((n, n))
        np.add.at(moves, (rows, mdp.next_state), np.where(mdp.terminated, 0.0, flow))
        enters = np.zeros((n, n))
        np.add.at(enters, (rows, self.entered), flow)
        u = np.linalg.solve((np.eye(n) - self.gamma * moves).T, self.weights)
        return u @ enters


def fit(
    mdp: TabularMDP,
    demos: Demos,
    *,
    features: str = "cells",
    gamma: float = 0.95,
    l2: float = 0.01,
    tol: float = 1e-4,
    max_iter: int = MAX_ITER,
) -> IrlResult:
    """The maximum causal entropy reward of ``demos`` (checked against ``mdp`` already): ascent
    from θ = 0 until the gradient is below ``tol`` per step of the demonstrations."""
    if not 0 <= gamma < 1:
        raise BadValue(f"gamma must be in [0, 1) for IRL (soft values can be infinite at 1), got {gamma}")
    if not (l2 >= 0 and math.isfinite(l2)):
        raise BadValue(f"l2 must be a finite number >= 0, got {l2}")
    obj = _Objective(mdp, demos, features, gamma, l2)
    theta = np.zeros(obj.phi.shape[1])
    value, grad, _ = obj.value(theta)
    steps: list[tuple[np.ndarray, np.ndarray]] = []
    scale = max(1, demos.n_steps)
    converged, it = False, 0
    while it < max_iter:
        it += 1
        if np.max(np.abs(grad)) <= tol * scale:
            converged = True
            break
        direction = _lbfgs_direction(grad, steps)
        step, slope = 1.0, float(direction @ grad)
        if slope <= 0:  # not an ascent direction: forget the history
            steps.clear()
            direction, slope = grad.copy(), float(grad @ grad)
        if not steps:
            step = min(1.0, 1.0 / max(np.max(np.abs(grad)), 1e-12))
        for _ in range(40):
            new = theta + step * direction
            new_value, new_grad, _ = obj.value(new)
            if new_value >= value + 1e-4 * step * slope:
                break
            step /= 2
        else:
            break
        steps.append((new - theta, new_grad - grad))
        del steps[:-_HISTORY]
        theta, value, grad = new, new_value, new_grad
    q, log_pi = obj.solve(theta)
    return IrlResult(
        features=features,
        reward=obj.phi @ theta,
        theta=theta,
        feature_names=obj.names,
        q=q,
        pi=np.exp(log_pi),
        loglik=float(np.sum(obj.counts * log_pi)),
        n_steps=demos.n_steps,
        iterations=it,
        converged=converged,
        gamma=gamma,
        l2=l2,
    )


def _lbfgs_direction(grad: np.ndarray, steps: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The L-BFGS ascent direction (two-loop recursion on the negated objective)."""
    d = grad.copy()
    alphas = []
    pairs = [(s, -y) for s, y in steps if float(s @ -y) > 1e-12]  # curvature of −objective
    for s, y in reversed(pairs):
        a = float(s @ d) / float(y @ s)
        alphas.append(a)
        d -= a * y
    if pairs:
        s, y = pairs[-1]
        d *= float(s @ y) / float(y @ y)
    for (s, y), a in zip(pairs, reversed(alphas)):
        b = float(y @ d) / float(y @ s)
        d += (a - b) * s
    return d


def policy_kl(mdp: TabularMDP, p: np.ndarray, q: np.ndarray, weights: np.ndarray) -> float:
    """Σ_s w(s)·KL(p(·|s) ‖ q(·|s)) / Σ w, over states with weight (nats)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, p * (np.log(p) - np.log(q)), 0.0).sum(axis=1)
    w = np.asarray(weights, dtype=np.float64)
    return float(np.sum(w * terms) / w.sum())
