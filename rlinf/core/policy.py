"""Policies read off a Q-table: greedy (ties split evenly or first index) and softmax, with a
stable log-sum-exp."""

from __future__ import annotations

import numpy as np


def logsumexp(q: np.ndarray, axis: int = -1) -> np.ndarray:
    """log Σ exp q along ``axis``, shifted by the max so large |q| never overflows."""
    top = np.max(q, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    return np.squeeze(top, axis) + np.log(np.sum(np.exp(q - top), axis=axis))


def softmax_policy(q: np.ndarray) -> np.ndarray:
    """π(a|s) = exp(Q(s,a) − V(s)) with V = log Σ_a exp Q: the soft-optimal policy of Table 3.1."""
    return np.exp(q - logsumexp(q)[..., None])


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """π(a|s) = 1/|argmax| on the maximising actions: the hard policy, ties split evenly."""
    best = q == np.max(q, axis=-1, keepdims=True)
    return best / best.sum(axis=-1, keepdims=True)


def argmax_policy(q: np.ndarray) -> np.ndarray:
    """π(a|s) = 1 on the first maximising action (``np.argmax``): the study's greedy policy."""
    return np.eye(q.shape[-1])[np.argmax(q, axis=-1)]


def entropy(pi: np.ndarray) -> np.ndarray:
    """Shannon entropy (nats) of each row of a policy."""
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(pi > 0, pi * np.log(pi), 0.0)
    return -terms.sum(axis=-1)
