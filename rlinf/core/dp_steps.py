"""The exact solvers one sweep at a time: value iteration, soft value iteration, the posterior.

Each sweep applies one backup to every state at once, from V_0 = 0 (the study's §3):

    hard       Q(s,a) = Σ_s' p·(r + γ·V(s')),            V = max_a Q
    soft       Q(s,a) = Σ_s' p·(β·r + γ·V(s')),          V = log Σ_a exp Q   (variational: E[V(s')])
    posterior  Q(s,a) = log Σ_s' p·exp(β·r + γ·V(s')),   V = log Σ_a exp Q   (exact: log E[exp V(s')])

:func:`sweeps` is the loop :func:`rlinf.core.exact.solve` runs, so its last sweep is solve's fixed
point; :func:`record` keeps every sweep for a page's slider, in reward units; :func:`trace_table`
is the ``solve --trace`` CSV.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from rlinf.core.errors import BadValue
from rlinf.core.mdp import TabularMDP
from rlinf.core.policy import argmax_policy, greedy_policy, logsumexp, softmax_policy

METHODS = ("hard", "soft", "posterior")
TRACE_COLUMNS = ("method", "sweep", "state", "row", "col", "v", "delta")
"""``solve --trace``: one row per (sweep, state), sweeps from 0 (:func:`start`, the values the
backups start from); ``v`` as solved (soft and posterior in β-scaled units, like ``solve``),
``delta`` = |V_k(s) − V_{k−1}(s)| (0 at sweep 0)."""
CHANGED_FRACTION = 0.5
"""A cell is among those that changed most in a sweep if its change is at least this share of
the sweep's largest change."""


@dataclass(frozen=True)
class Sweep:
    """The values after sweep ``index`` of one backup (soft and posterior in β-scaled units)."""

    method: str
    beta: float
    index: int
    """0 for the start (:func:`start`), 1 for the first backup; the converged sweep's index is
    solve's ``iterations``."""
    q: np.ndarray
    """float[S, A]; terminal rows 0."""
    v: np.ndarray
    """float[S]."""
    delta: np.ndarray
    """float[S]: |V_k(s) − V_{k−1}(s)|."""
    converged: bool
    """The sup-norm change fell below solve's tolerance: this is the fixed point."""
    as_printed: bool = False

    @property
    def pi(self) -> np.ndarray:
        """float[S, A]: greedy (ties split; first index as printed) for hard, exp(Q − V) otherwise."""
        if self.method != "hard":
            return softmax_policy(self.q)
        return argmax_policy(self.q) if self.as_printed else greedy_policy(self.q)

    @property
    def residual(self) -> float:
        """max_s |V_k(s) − V_{k−1}(s)|, the convergence curve's y."""
        return float(np.max(self.delta))

    @property
    def unit(self) -> float:
        """Divide values by this for reward units: β for soft and posterior, 1 for hard."""
        return 1.0 if self.method == "hard" else self.beta


def live_states(mdp: TabularMDP) -> np.ndarray:
    """bool[S]: the states an agent stands in and acts from (not terminal, not masked in pictures)."""
    keep = ~mdp.terminal
    if mdp.grid is not None:
        keep &= ~mdp.grid.unreachable
    return keep


def check(method: str, beta: float, gamma: float) -> None:
    """ValueError naming the first argument a backup cannot take."""
    if method not in METHODS:
        raise BadValue(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    if not (beta > 0 and np.isfinite(beta)):
        raise BadValue(f"beta must be > 0, got {beta}")
    if not 0 <= gamma <= 1:
        raise BadValue(f"gamma must be in [0, 1], got {gamma}")


def sweeps(
    mdp: TabularMDP,
    method: str = "hard",
    *,
    beta: float = 1.0,
    gamma: float = 0.95,
    tol: float = 1e-10,
    max_iter: int = 200_000,
    as_printed: bool = False,
) -> Iterator[Sweep]:
    """Sweeps 1, 2, ... until one converges (sup-norm change ≤ tol·max(1, |V|)), ``max_iter``
    sweeps were made, or the values overflowed (that last sweep is yielded, not converged).

    ``as_printed`` runs the study's appendix updates (see :func:`rlinf.core.exact.solve`). Arguments
    are checked at once, not at the first sweep.
    """
    check(method, beta, gamma)
    return _sweeps(mdp, method, beta, gamma, tol, max_iter, as_printed)


def start(mdp: TabularMDP, method: str, beta: float = 1.0, as_printed: bool = False) -> Sweep:
    """Sweep 0, where the backups start: V_0 = 0, except that terminal states hold their terminal
    value from the start, the one every later sweep gives them (as printed, soft and posterior:
    log |A|, the never-updated Q row's log Σ exp 0; otherwise 0). One convention from sweep 0 on."""
    v = np.zeros(mdp.n_states)
    v[mdp.terminal] = np.log(mdp.n_actions) if as_printed and method != "hard" else 0.0
    q = np.zeros((mdp.n_states, mdp.n_actions))
    return Sweep(method, beta, 0, q, v, np.zeros(mdp.n_states), False, as_printed)


def _sweeps(
    mdp: TabularMDP, method: str, beta: float, gamma: float, tol: float, max_iter: int, as_printed: bool
) -> Iterator[Sweep]:
    scale = 1.0 if method == "hard" else beta
    live = (mdp.prob > 0) if as_printed else (mdp.prob > 0) & ~mdp.terminated
    v_terminal = np.log(mdp.n_actions) if as_printed and method != "hard" else 0.0
    reward = scale * mdp.reward
    with np.errstate(divide="ignore"):
        log_p = np.log(mdp.prob)
    v = start(mdp, method, beta, as_printed).v
    for it in range(1, max_iter + 1):
        future = np.where(live, gamma * v[mdp.next_state], 0.0)
        if method == "posterior":
            q = logsumexp(log_p + reward + future, axis=2)
        else:
            q = np.sum(mdp.prob * (reward + future), axis=2)
        v_new = q.max(axis=1) if method == "hard" else logsumexp(q, axis=1)
        v_new[mdp.terminal] = v_terminal
        change = np.abs(v_new - v)
        delta = np.max(change)
        v = v_new
        finite = bool(np.isfinite(delta))
        converged = finite and bool(delta <= tol * max(1.0, np.max(np.abs(v))))
        q[mdp.terminal] = 0.0
        yield Sweep(method, beta, it, q, v, change, converged, as_printed)
        if converged or not finite:
            return


@dataclass(frozen=True)
class Record:
    """Every sweep of one backup kept as arrays, in reward units; row k is after sweep k."""

    method: str
    beta: float
    gamma: float
    v: np.ndarray
    """float[K+1, S]: V_k / unit; row 0 is V_0 (:func:`start`: 0, as printed log|A|/β at terminal cells)."""
    pi: np.ndarray
    """float32[K+1, S, A]: the policy of sweep k, for arrows; row 0 zeros (no policy before a sweep)."""
    delta: np.ndarray
    """float[K+1, S]: |V_k − V_{k−1}| / unit; row 0 zeros."""
    converged: bool
    """The last sweep is the fixed point (False: the sweep cap came first, or values overflowed)."""

    @property
    def n_sweeps(self) -> int:
        return self.v.shape[0] - 1

    @property
    def residuals(self) -> np.ndarray:
        """float[K]: max_s |V_k − V_{k−1}| for k = 1..K, in reward units."""
        return self.delta[1:].max(axis=1)

    def sweeps_to(self, threshold: float) -> int | None:
        """The first sweep whose largest change is at most ``threshold`` (reward units), if any."""
        hit = np.flatnonzero(self.residuals <= threshold)
        return int(hit[0]) + 1 if hit.size else None

    def changed_most(self, k: int, among: np.ndarray | None = None) -> np.ndarray:
        """States (of the bool[S] mask ``among``, e.g. the cells an agent stands in; default all)
        whose change in sweep k is at least CHANGED_FRACTION of the largest change among them."""
        change = np.where(among, self.delta[k], 0.0) if among is not None else self.delta[k]
        top = change.max(initial=0.0)
        return np.flatnonzero(change >= CHANGED_FRACTION * top) if top > 0 else np.array([], dtype=np.int64)


def record(
    mdp: TabularMDP,
    method: str,
    *,
    beta: float,
    gamma: float,
    max_sweeps: int,
    as_printed: bool = False,
) -> Record:
    """Run :func:`sweeps` to convergence (or ``max_sweeps``) and keep them all, read-only."""
    unit = 1.0 if method == "hard" else beta
    v0 = start(mdp, method, beta, as_printed).v / unit  # the trace's sweep 0, the same convention
    v, pi, delta = [v0], [np.zeros((mdp.n_states, mdp.n_actions))], [np.zeros(mdp.n_states)]
    converged = False
    for sweep in sweeps(mdp, method, beta=beta, gamma=gamma, max_iter=max_sweeps, as_printed=as_printed):
        v.append(sweep.v / unit)
        pi.append(sweep.pi)
        delta.append(sweep.delta / unit)
        converged = sweep.converged
    arrays = [np.stack(v), np.stack(pi).astype(np.float32), np.stack(delta)]
    for a in arrays:
        a.flags.writeable = False
    return Record(method, beta, gamma, *arrays, converged=converged)


def trace_table(mdp: TabularMDP, items: Iterable[Sweep]) -> dict[str, np.ndarray]:
    """The TRACE_COLUMNS table of some sweeps; ``row``/``col`` are −1 off-grid (Taxi)."""
    items = list(items)
    n = mdp.n_states
    states = np.arange(n)
    if mdp.grid is not None:
        row, col = np.divmod(states, mdp.grid.shape[1])
    else:
        row = col = np.full(n, -1)
    k = len(items)
    return {
        "method": np.repeat(np.array([s.method for s in items], dtype=object), n),
        "sweep": np.repeat(np.array([s.index for s in items], dtype=np.int64), n),
        "state": np.tile(states, k),
        "row": np.tile(row, k),
        "col": np.tile(col, k),
        "v": np.concatenate([s.v for s in items]) if items else np.zeros(0),
        "delta": np.concatenate([s.delta for s in items]) if items else np.zeros(0),
    }
