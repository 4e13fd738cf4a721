"""Perturbed copies of a compiled grid world: a slip, a wind, a moved start — each of strength p.

The learners train on the world as registered; the robustness study evaluates their policies on
these copies, built from the same dense arrays (no gymnasium call), so every outcome of a
perturbed move is one of the base world's own moves with that move's reward and ending:

    slip    the chosen move is made with probability 1 − p; with probability p it is one of the
            other three compass moves instead, each p/3 (the backwards move included — unlike
            CliffWalkingSlippery-v1, which moves perpendicular a third of the time each).
    wind    with probability p the wind replaces the chosen move by a move one row down (towards
            CliffWalking's cliff); choosing down is unaffected.
    start   with probability p the episode starts in a cell drawn uniformly from the cells an
            agent can stand in (not a hazard, not a goal) instead of the registered start; the
            dynamics are unchanged (a cliff still sends the agent back to the registered start).

At p = 0 every kind is the base world again, outcome for outcome.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP

KINDS = ("slip", "wind", "start")
"""The perturbations, as the CLI and the CSV spell them."""
DOWN = (1.0, 0.0)
"""(d_row, d_col) of the move the wind forces."""


class PerturbError(UserError, ValueError):
    """A world or strength the perturbations cannot be built for (one line)."""


def perturbed(mdp: TabularMDP, kind: str, p: float) -> TabularMDP:
    """The world ``mdp`` under perturbation ``kind`` of strength ``p`` in [0, 1]."""
    if kind not in KINDS:
        raise PerturbError(f"unknown perturbation {kind!r}: choose one of {', '.join(KINDS)}")
    if not 0.0 <= p <= 1.0:
        raise PerturbError(f"perturbation p must be in [0, 1], got {p}")
    _check_compass(mdp)
    if kind == "start":
        return moved_start(mdp, p)
    n_a = mdp.n_actions
    actions = np.arange(n_a)
    if kind == "slip":
        # outcome column j of action a is the move (a + j) % A: column 0 is the intended one
        moves = (actions[:, None] + actions[None, :]) % n_a
        weights = np.array([1.0 - p] + [p / (n_a - 1)] * (n_a - 1))[None, :].repeat(n_a, 0)
    else:
        down = _action_towards(mdp, DOWN)
        moves = np.stack([actions, np.full(n_a, down)], axis=1)
        weights = np.stack([np.where(actions == down, 1.0, 1.0 - p), np.where(actions == down, 0.0, p)], axis=1)
    return _mixture(mdp, moves, weights)


def moved_start(mdp: TabularMDP, p: float) -> TabularMDP:
    """``mdp`` whose episodes start with probability ``p`` in a uniformly drawn standable cell."""
    cells = standable(mdp)
    uniform = cells / cells.sum()
    return replace(mdp, start=(1.0 - p) * mdp.start + p * uniform)


def standable(mdp: TabularMDP) -> np.ndarray:
    """bool[S]: cells an agent can stand in — not a hazard, not a goal, not a terminal state."""
    grid = mdp.grid
    cells = ~mdp.terminal & ~grid.unreachable
    cells[list(grid.hazards)] = False
    cells[list(grid.goals)] = False
    return cells


def _mixture(mdp: TabularMDP, moves: np.ndarray, weights: np.ndarray) -> TabularMDP:
    """Action a makes move ``moves[a, j]`` with probability ``weights[a, j]``, each move with its
    base outcomes; outcome columns no (state, action) uses are dropped."""
    n_s, n_a, n_k = mdp.prob.shape
    m = moves.shape[1]
    prob = weights[None, :, :, None] * mdp.prob[:, moves, :]  # [S, A, m, K]
    prob = prob.reshape(n_s, n_a, m * n_k)
    used = np.any(prob > 0, axis=(0, 1))

    def take(arr: np.ndarray) -> np.ndarray:
        return arr[:, moves, :].reshape(n_s, n_a, m * n_k)[:, :, used]

    return replace(
        mdp,
        prob=prob[:, :, used],
        next_state=take(mdp.next_state),
        reward=take(mdp.reward),
        terminated=take(mdp.terminated),
    )


def _check_compass(mdp: TabularMDP) -> None:
    grid = mdp.grid
    if grid is None or mdp.n_actions != 4 or grid.action_vectors.shape != (4, 2):
        raise PerturbError(f"{mdp.env_id} is not a grid world with four compass moves: it cannot slip or blow")


def _action_towards(mdp: TabularMDP, vector: tuple[float, float]) -> int:
    hits = np.flatnonzero(np.all(mdp.grid.action_vectors == np.asarray(vector), axis=1))
    if hits.size != 1:
        raise PerturbError(f"{mdp.env_id} has no single action moving {vector}")
    return int(hits[0])
