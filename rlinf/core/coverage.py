"""How widely a policy covers a grid world, read off its exact discounted state occupancy.

The study credits soft optimality with "better robustness (due to wider coverage of states)".
Three readings of coverage, each from the normalised occupancy d (rlinf.core.chain.discounted):

    occupancy_entropy   −Σ d·log d (nats): 0 for one cell, log(#cells) for all cells alike
    visited_fraction    share of the standable cells with d ≥ VISIT_FLOOR
    cliff_distance      Σ d·(Manhattan distance to the nearest hazard cell): how far from the
                        cliff the policy keeps, on average over its time
"""

from __future__ import annotations

import numpy as np

from rlinf.core.mdp import TabularMDP
from rlinf.core.perturb import standable

VISIT_FLOOR = 1e-3
"""Occupancy share from which a cell counts as visited (one step in a thousand)."""
COVERAGE_COLUMNS = ("occupancy_entropy", "visited_fraction", "cliff_distance")


def hazard_distance(mdp: TabularMDP) -> np.ndarray:
    """float[S]: each cell's Manhattan distance to the nearest hazard (inf if the world has none)."""
    rows, cols = mdp.grid.shape
    r, c = np.divmod(np.arange(rows * cols), cols)
    hazards = np.asarray(mdp.grid.hazards, dtype=np.int64)
    if hazards.size == 0:
        return np.full(rows * cols, np.inf)
    hr, hc = np.divmod(hazards, cols)
    return (np.abs(r[:, None] - hr[None]) + np.abs(c[:, None] - hc[None])).min(axis=1).astype(np.float64)


def coverage(mdp: TabularMDP, occupancy: np.ndarray) -> dict[str, np.ndarray]:
    """The three coverage measures of normalised occupancies ``occupancy`` (float[B, S])."""
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(occupancy > 0, occupancy * np.log(occupancy), 0.0)
    cells = standable(mdp)
    distance = hazard_distance(mdp)
    return {
        "occupancy_entropy": -terms.sum(axis=1),
        "visited_fraction": (occupancy[:, cells] >= VISIT_FLOOR).sum(axis=1) / cells.sum(),
        "cliff_distance": occupancy @ distance if np.all(np.isfinite(distance)) else np.full(len(occupancy), np.nan),
    }
