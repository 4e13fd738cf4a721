"""Both greedy readings of many Q-tables in one pass without the GIL: the fine-tuning's Q-learning
lanes are read by both tie rules after every episode, which as numpy calls (max, compare, sum,
divide; argmax, eye) held the GIL for most of that learner's time."""

from __future__ import annotations

import numba as nb
import numpy as np


def greedy_policies(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float[n, S, A] twice: ``policy_of(q, False, "argmax")`` (1 on the first maximising action)
    and ``policy_of(q, False, "split")`` (1/k on each of k maximising actions), the same numbers."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    first, split = np.zeros(q.shape), np.zeros(q.shape)
    _greedy(q.reshape(-1, q.shape[-1]), first.reshape(-1, q.shape[-1]), split.reshape(-1, q.shape[-1]))
    return first, split


@nb.njit(cache=True, nogil=True)
def _greedy(q, first, split):
    """Per row: the first arg max (as ``np.argmax``) gets 1; every action equal to the max gets
    1/count (as ``best / best.sum()``, a float64 division)."""
    n_rows, n_a = q.shape
    for row in range(n_rows):
        top, at = q[row, 0], 0
        for a in range(1, n_a):
            if q[row, a] > top:
                top, at = q[row, a], a
        first[row, at] = 1.0
        count = 0
        for a in range(n_a):
            if q[row, a] == top:
                count += 1
        for a in range(n_a):
            if q[row, a] == top:
                split[row, a] = 1.0 / count
