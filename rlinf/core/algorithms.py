"""The compiled training kernels: Q-learning, SARSA, Expected SARSA and soft Q-learning.

One numba kernel trains one seed for a chunk of episodes against the compiled model
(``rlinf.core.mdp.TabularMDP``), carrying Q, the RNG state and visit counts in and out so that
chunked training is bit-for-bit one long call. ``nogil=True`` lets seeds (and the web server)
share both cores. The update rules, with V(s') = 0 when the step terminated:

    q               target = r + γ·max_a' Q(s', a')
    sarsa           target = r + γ·Q(s', a'),  a' ~ ε-greedy(s')
    expected_sarsa  target = r + γ·Σ_a' π_ε(a'|s')·Q(s', a')
    soft            target = β·r + γ·log Σ_a' exp Q(s', a')      (the study's Table 3.1)

    Q(s, a) += α·(target − Q(s, a))

Behaviour is ε-uniform; otherwise greedy with ties broken at random (hard algorithms) or
softmax(Q) (soft). An episode cut by the step cap is truncated: it still bootstraps.

``as_printed`` (q and soft only) follows the study's appendix code instead: greedy is
``np.argmax`` (the first maximising index, no random draw), and no step is masked, so a step
into the terminal state bootstraps from its never-updated row (hard: max 0 = 0; soft:
log Σ exp 0 = log|A|). Its step cap is a safety cap far above any episode (config.py).

A chunk is all or nothing: cancelled from another thread (Stop in the dashboard) or diverged to
inf/NaN, it leaves the state as it was, so results never depend on where chunks were cut.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba as nb
import numpy as np

from rlinf.core.config import ALGOS
from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP
from rlinf.core.rng import seed_state, uniform

ALGO_CODES = {name: code for code, name in enumerate(ALGOS)}
_Q, _SARSA, _EXPECTED_SARSA, _SOFT = (ALGO_CODES[a] for a in ALGOS)


@dataclass(frozen=True)
class Hyper:
    """The parameters a running run may change between chunks."""

    algo: str
    alpha: float
    gamma: float
    beta: float
    eps_start: float
    eps_end: float
    eps_decay: float
    max_steps: int
    as_printed: bool = False
    """The appendix code's semantics (see the module docstring)."""

    def epsilon(self, episode: int) -> float:
        """The study's schedule: ε_e = max(ε_start − e·decay, ε_end) (``train_chunk`` computes the
        same numbers for a whole chunk at once)."""
        return max(self.eps_start - episode * self.eps_decay, self.eps_end)


@dataclass
class AgentState:
    """What training carries from chunk to chunk, one slice per seed."""

    q: np.ndarray
    """float64[n_seeds, S, A] (soft: in the study's β-scaled units)."""
    rng: np.ndarray
    """uint64[n_seeds, 4] xoshiro256+ states."""
    visits: np.ndarray
    """int64[n_seeds, S]: how often each state was stood in."""
    episode: int = 0
    """Global index of the next episode."""

    @classmethod
    def fresh(cls, mdp: TabularMDP, seeds: list[int]) -> AgentState:
        return cls(
            q=np.zeros((len(seeds), mdp.n_states, mdp.n_actions)),
            rng=np.stack([seed_state(s) for s in seeds]),
            visits=np.zeros((len(seeds), mdp.n_states), dtype=np.int64),
        )

    def copy(self) -> AgentState:
        return AgentState(self.q.copy(), self.rng.copy(), self.visits.copy(), self.episode)


class DivergenceError(UserError, ValueError):
    """Training overflowed float64 (rewards or β too large); the message says what to lower."""

    def __init__(self, message: str, episode0: int = 0) -> None:
        super().__init__(message)
        self.episode0 = episode0
        """The first episode of the chunk that overflowed."""


@dataclass(frozen=True)
class ChunkResult:
    """Per-episode outcomes of one chunk; arrays are [n_seeds, n_episodes]."""

    episode0: int
    returns: np.ndarray
    lengths: np.ndarray
    truncated: np.ndarray
    entropy: np.ndarray
    """Mean over the episode's steps of the entropy (nats) of the policy without exploration."""
    epsilon: np.ndarray
    """float64[n_episodes]: ε used in each episode (same for every seed)."""

    @property
    def n_episodes(self) -> int:
        return self.returns.shape[1]

    @property
    def steps(self) -> int:
        return int(self.lengths.sum())


_POOL = ThreadPoolExecutor(max_workers=os.cpu_count() or 2, thread_name_prefix="rlinf-kernel")
"""One process-wide pool: all runs' seeds share the cores instead of oversubscribing them."""


def train_chunk(
    mdp: TabularMDP,
    state: AgentState,
    hyper: Hyper,
    n_episodes: int,
    cancel: np.ndarray | None = None,
    *,
    threads: bool = True,
) -> ChunkResult | None:
    """Train every seed for ``n_episodes`` more episodes, updating ``state`` in place (seeds on
    the kernel's thread pool, or one after another on this thread with ``threads=False``).

    ``cancel`` (uint8[1]) lets another thread interrupt: once ``cancel[0]`` is set, every seed
    stops within about a thousand steps, ``state`` is left unchanged and None is returned.
    DivergenceError (``state`` unchanged) if Q or a return overflowed to inf/NaN.
    """
    n_seeds = state.q.shape[0]
    e0 = state.episode
    epsilon = np.maximum(hyper.eps_start - np.arange(e0, e0 + n_episodes) * hyper.eps_decay, hyper.eps_end)
    returns = np.zeros((n_seeds, n_episodes))
    lengths = np.zeros((n_seeds, n_episodes), dtype=np.int64)
    truncated = np.zeros((n_seeds, n_episodes), dtype=np.bool_)
    entropy = np.zeros((n_seeds, n_episodes))
    completed = np.zeros(n_seeds, dtype=np.int64)
    flag = np.zeros(1, dtype=np.uint8) if cancel is None else cancel
    model = _kernel_model(mdp)
    before = state.copy()

    def run_seed(i: int) -> None:
        completed[i] = _train_seed(
            ALGO_CODES[hyper.algo],
            *model,
            state.q[i],
            state.rng[i],
            state.visits[i],
            epsilon,
            hyper.alpha,
            hyper.gamma,
            hyper.beta,
            hyper.max_steps,
            hyper.as_printed,
            returns[i],
            lengths[i],
            truncated[i],
            entropy[i],
            flag,
        )

    if n_seeds == 1 or not threads:
        args = (hyper.alpha, hyper.gamma, hyper.beta, hyper.max_steps, hyper.as_printed)
        _train_seeds(
            ALGO_CODES[hyper.algo],
            *model,
            state.q,
            state.rng,
            state.visits,
            epsilon,
            *args,
            returns,
            lengths,
            truncated,
            entropy,
            flag,
            completed,
        )
    else:
        list(_POOL.map(run_seed, range(n_seeds)))
    if (completed < n_episodes).any():
        _restore(state, before)
        return None
    if not (np.isfinite(state.q).all() and np.isfinite(returns).all()):
        _restore(state, before)
        raise DivergenceError(_divergence_message(mdp, hyper, e0, n_episodes), e0)
    state.episode += n_episodes
    return ChunkResult(e0, returns, lengths, truncated, entropy, epsilon)


def _restore(state: AgentState, before: AgentState) -> None:
    state.q[...], state.rng[...], state.visits[...] = before.q, before.rng, before.visits


def _divergence_message(mdp: TabularMDP, hyper: Hyper, e0: int, n_episodes: int) -> str:
    largest = float(np.abs(mdp.reward).max())
    soft = hyper.algo == "soft"
    scale = f" times β = {hyper.beta:g}" if soft else ""
    fix = "smaller rewards or a smaller β" if soft else "smaller rewards"
    return (
        f"{hyper.algo} training overflowed to inf/NaN in episodes {e0}..{e0 + n_episodes - 1} "
        f"(largest |reward| {largest:g}{scale}); use {fix}"
    )


def _kernel_model(mdp: TabularMDP) -> tuple[np.ndarray, ...]:
    """The arrays the kernel reads, cached on the (frozen) model."""
    cached = mdp.__dict__.get("_kernel_arrays")
    if cached is None:
        cached = (
            mdp.prob_cumulative,
            mdp.next_state,
            mdp.reward.astype(np.float64),
            mdp.terminated.astype(np.bool_),
            mdp.start_cumulative,
        )
        object.__setattr__(mdp, "_kernel_arrays", cached)
    return cached


@nb.njit(cache=True, nogil=True)
def _train_seeds(
    algo,
    cum_prob,
    next_state,
    reward,
    terminated,
    start_cum,
    q,
    rng,
    visits,
    epsilon,
    alpha,
    gamma,
    beta,
    max_steps,
    printed,
    returns,
    lengths,
    truncated,
    entropy,
    cancel,
    completed,
):
    """:func:`_train_seed` for every seed in turn, in one call: a one-thread chunk of many seeds
    and few episodes (fine-tuning trains one episode at a time) pays no Python call per seed."""
    for i in range(q.shape[0]):
        completed[i] = _train_seed(
            algo,
            cum_prob,
            next_state,
            reward,
            terminated,
            start_cum,
            q[i],
            rng[i],
            visits[i],
            epsilon,
            alpha,
            gamma,
            beta,
            max_steps,
            printed,
            returns[i],
            lengths[i],
            truncated[i],
            entropy[i],
            cancel,
        )


_LOG = np.log(np.arange(1, 65, dtype=np.float64))
"""log(n) for n tied actions, so hard agents pay no log per step."""


@nb.njit(cache=True, nogil=True)
def _train_seed(
    algo,
    cum_prob,
    next_state,
    reward,
    terminated,
    start_cum,
    q,
    rng,
    visits,
    epsilon,
    alpha,
    gamma,
    beta,
    max_steps,
    printed,
    out_return,
    out_length,
    out_truncated,
    out_entropy,
    cancel,
):
    """Train one seed for len(epsilon) episodes; return how many it finished before ``cancel[0]``
    was set (every step's 1024th checks it). See the module docstring for the rules.

    One flat function on purpose: numba does not inline small helper calls well, and the
    flat loop runs several times faster. SARSA keeps its update pending until a' is chosen
    (Sutton & Barto's order: choose A' from Q, then update Q(S, A)).
    """
    n_a = q.shape[1]
    soft = algo == _SOFT
    sarsa = algo == _SARSA
    scale = beta if soft else 1.0
    w = np.empty(n_a)  # soft: exp(Q(s, b) - top) of the row being stood in
    for e in range(epsilon.shape[0]):
        if cancel[0]:
            return e
        eps = epsilon[e]
        s = 0
        if start_cum[0] < 1.0:
            u = uniform(rng)
            while u >= start_cum[s]:
                s += 1
        total = 0.0
        ent_sum = 0.0
        t = 0
        pending = False
        last = False
        known = False  # soft: top, w and weight below hold for Q(s, ·) (computed as Q(s', ·) last step)
        top = 0.0  # max_b Q(s, b)
        weight = 0.0  # soft: sum of w
        log_weight = 0.0  # soft: log(weight)
        p_s = 0
        p_a = 0
        p_r = 0.0
        while True:
            if (t & 1023) == 1023 and cancel[0]:
                return e
            # -- behaviour action at s, and the entropy of the policy without exploration --
            explore = uniform(rng) < eps
            if not known:
                top = q[s, 0]
                for b in range(1, n_a):
                    top = max(top, q[s, b])
                if soft:
                    weight = 0.0
                    for b in range(n_a):
                        w[b] = math.exp(q[s, b] - top)
                        weight += w[b]
                    log_weight = math.log(weight)
            a = 0
            if soft:
                weighted = 0.0
                for b in range(n_a):
                    weighted += w[b] * (q[s, b] - top)
                ent = log_weight - weighted / weight
                if not explore:
                    u = uniform(rng) * weight
                    a = n_a - 1
                    acc = 0.0
                    for b in range(n_a - 1):
                        acc += w[b]
                        if u < acc:
                            a = b
                            break
            elif printed:
                ent = 0.0
                while a < n_a - 1 and q[s, a] != top:
                    a += 1
            else:
                ties = 0
                for b in range(n_a):
                    if q[s, b] == top:
                        ties += 1
                ent = _LOG[ties - 1] if ties <= _LOG.shape[0] else math.log(ties)
                if not explore:
                    pick = int(uniform(rng) * ties) if ties > 1 else 0
                    for b in range(n_a):
                        if q[s, b] == top:
                            if pick == 0:
                                a = b
                                break
                            pick -= 1
            if explore:
                a = min(int(uniform(rng) * n_a), n_a - 1)
            if pending:
                q[p_s, p_a] += alpha * (p_r + gamma * q[s, a] - q[p_s, p_a])
                pending = False
            if last:
                break
            # -- one step of the model --
            visits[s] += 1
            ent_sum += ent
            k = 0
            if cum_prob[s, a, 0] < 1.0:
                u = uniform(rng)
                while u >= cum_prob[s, a, k]:
                    k += 1
            s2 = next_state[s, a, k]
            r = reward[s, a, k]
            done = terminated[s, a, k]
            total += r
            t += 1
            # -- the update (soft: Q(s', ·)'s exponentials are kept for the next step unless it changes them) --
            known = False
            target = scale * r
            if sarsa and not done:
                pending, p_s, p_a, p_r = True, s, a, target
            else:
                if printed or not done:
                    best = q[s2, 0]
                    for b in range(1, n_a):
                        best = max(best, q[s2, b])
                    if algo == _Q:
                        target += gamma * best
                    elif algo == _EXPECTED_SARSA:
                        mean = 0.0
                        for b in range(n_a):
                            mean += q[s2, b]
                        target += gamma * (eps * mean / n_a + (1.0 - eps) * best)
                    else:
                        top = best
                        weight = 0.0
                        for b in range(n_a):
                            w[b] = math.exp(q[s2, b] - top)
                            weight += w[b]
                        log_weight = math.log(weight)
                        target += gamma * (top + log_weight)
                        known = s2 != s
                q[s, a] += alpha * (target - q[s, a])
            if done or t >= max_steps:
                out_truncated[e] = not done
                if not pending:
                    break
                last = True  # SARSA bootstraps a truncated step from a' chosen at s'
            s = s2
        out_return[e] = total
        out_length[e] = t
        out_entropy[e] = ent_sum / t
    return epsilon.shape[0]
