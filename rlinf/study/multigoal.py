"""The multi-goal world the study's §4 claims are tested on: its settings, its worlds, pretraining,
and exact measurements of a policy. The experiments live in :mod:`rlinf.study.goals` (which goal do
hard and soft agents reach?) and :mod:`rlinf.study.finetune` (are soft policies easier to fine-tune?).

On ``rlinf/MultiGoal-v0`` (start in the centre, four equally paying goals) hard Q-learning from
Q = 0 learns bit-for-bit equal values for the four first moves: the world is symmetric. How the
hard agent's policy without exploration reads those ties decides what "commitment" means, so it
is a labelled choice (:data:`HARD_POLICIES`): ``argmax`` is Table 3.1's deterministic greedy
policy (``np.argmax``, the first maximising action), ``split`` spreads a tie evenly. ``perturb``
removes the measure-zero ties instead: each goal then pays 10 + u, u ~ U(−EPS, EPS), drawn once
per run from the first seed. Soft agents act by softmax(Q), Q in the study's β-scaled units.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numba as nb
import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.core.blocks import stack_chunks
from rlinf.core.cancel import Cancelled, check, finished
from rlinf.core.config import (
    MAX_EPISODES,
    MAX_SEED,
    MAX_SEED_EPISODES,
    MAX_SEEDS,
    RANGES,
    ConfigError,
    TrainConfig,
    check_beta,
)
from rlinf.core.envs import GOAL_NAMES, MULTIGOAL_GOAL_REWARD, MULTIGOAL_SIZE, goal_index
from rlinf.core.errors import BadValue
from rlinf.core.history import History
from rlinf.core.mdp import TabularMDP, compile_env, make_env
from rlinf.core.policy import policy_without_exploration
from rlinf.core.progress import Progress, advance
from rlinf.study.distributed import cell_seeds, ray_map

MAX_SIZE = 51
"""Largest side of the multi-goal world: 2,601 states, so 1,000 seeds' Q-tables and visit
counts stay near 170 MB (``--size`` had no bound: 100,001 took 22 GB before it was killed)."""
SIZE_RANGE = f"an odd whole number in 5..{MAX_SIZE}"
"""The side's allowed values, as the CLI's help and the errors say them."""

ENV_ID = "rlinf/MultiGoal-v0"
OUTCOMES = (*GOAL_NAMES, "none")
"""Where an episode can end: one of the four goals, or "none" when the step cap cut it."""
NONE = len(GOAL_NAMES)
"""Index of "none" in :data:`OUTCOMES`."""
AGENTS = ("hard", "soft")
"""Q-learning and soft Q-learning."""
HARD_POLICIES = ("argmax", "split")
"""How a hard agent acts without exploration: first-index arg max (Table 3.1, the default) or
greedy with ties split evenly."""
ALGO = {"hard": "q", "soft": "soft"}
"""The training algorithm of each agent."""
PERTURB_STREAM = 2_000_029
"""The goal-reward perturbation of a run with first seed ``s`` is drawn from
``np.random.default_rng(s + PERTURB_STREAM)``."""


# -- measuring a policy ---------------------------------------------------------------------


@dataclass(frozen=True)
class Rollouts:
    """Sampled episodes of one policy per seed; arrays are [n_seeds, n_rollouts]."""

    goal: np.ndarray
    """int: index into :data:`OUTCOMES` (NONE when the step cap cut the episode)."""
    returns: np.ndarray
    lengths: np.ndarray

    def counts(self) -> np.ndarray:
        """int[n_seeds, 5]: rollouts ending at each of :data:`OUTCOMES`."""
        return np.stack([np.bincount(g, minlength=len(OUTCOMES)) for g in self.goal])


@dataclass(frozen=True)
class GoalCounts:
    """Where sampled episodes of one policy per seed ended, without the episodes: what the page
    draws, 40 bytes a seed however many rollouts were sampled."""

    counts: np.ndarray
    """int[n_seeds, 5]: rollouts ending at each of :data:`OUTCOMES`."""
    steps: int
    """Steps of all the rollouts together (their lengths summed)."""

    def mean_length(self) -> float:
        """The rollouts' mean length, as ``Rollouts.lengths.mean()`` gives it (that float64 sum
        of whole numbers is exact, so one division of the exact sum is the same number)."""
        return self.steps / int(self.counts.sum())


def policy_of(q: np.ndarray, soft: bool, hard_policy: str = "argmax") -> np.ndarray:
    """The policy without exploration: softmax(Q) for soft agents; for hard agents the first-index
    arg max (``hard_policy="argmax"``) or greedy with ties split evenly (``"split"``)."""
    if hard_policy not in HARD_POLICIES:
        raise ConfigError(f"unknown hard policy {hard_policy!r}: choose one of {', '.join(HARD_POLICIES)}")
    return policy_without_exploration(q, soft=soft, ties="first" if hard_policy == "argmax" else "split")


def rollouts(
    mdp: TabularMDP, pi: np.ndarray, n_rollouts: int, *, seed: int = 0, max_steps: int | None = None
) -> Rollouts:
    """``n_rollouts`` episodes of each seed's policy ``pi[n_seeds, S, A]``, simulated side by side."""
    n_seeds = np.shape(pi)[0]
    goal = np.empty(n_seeds * n_rollouts, dtype=np.int64)
    returns = np.empty(n_seeds * n_rollouts)
    lengths = np.empty(n_seeds * n_rollouts, dtype=np.int64)
    for rows, outcome, length, ret in _simulate(mdp, pi, n_rollouts, seed, max_steps, with_returns=True):
        goal[rows], returns[rows], lengths[rows] = outcome, ret, length
    shape = (n_seeds, n_rollouts)
    return Rollouts(goal.reshape(shape), returns.reshape(shape), lengths.reshape(shape))


def count_rollouts(
    mdp: TabularMDP,
    pi: np.ndarray,
    n_rollouts: int,
    *,
    seed: int = 0,
    max_steps: int | None = None,
    cancel: np.ndarray | None = None,
) -> GoalCounts:
    """:func:`rollouts` counted as its episodes end (the same draws, so the same counts), never
    holding the episodes. ``cancel``: Cancelled once ``cancel[0]`` is set, checked every step."""
    n_seeds = np.shape(pi)[0]
    counts = np.zeros(n_seeds * len(OUTCOMES), dtype=np.int64)
    steps = 0
    for rows, outcome, length, _ in _simulate(mdp, pi, n_rollouts, seed, max_steps, cancel=cancel):
        key = rows // n_rollouts  # the seed index, then (seed, outcome) as one index, in place
        key *= len(OUTCOMES)
        key += outcome
        counts += np.bincount(key, minlength=counts.size)  # no temporary beyond the counts
        steps += length * rows.size
    return GoalCounts(counts.reshape(n_seeds, len(OUTCOMES)), steps)


SIM_BLOCK = 1 << 16
"""Running episodes drawn for at a time within a step (a few MiB of temporaries)."""


def _simulate(
    mdp: TabularMDP,
    pi: np.ndarray,
    n_rollouts: int,
    seed: int,
    max_steps: int | None,
    *,
    with_returns: bool = False,
    cancel: np.ndarray | None = None,
) -> Iterator[tuple[np.ndarray, np.ndarray | int, int, np.ndarray | None]]:
    """Each seed's rollouts of ``pi[n_seeds, S, A]``, simulated side by side from one random
    stream: yields, step by step, the episodes that just ended as (rows, outcome, length, their
    returns if ``with_returns``), a row being ``seed index * n_rollouts + rollout``; after the
    cap, the episodes still running, with outcome NONE.

    Only the running episodes are held (row, state, return), in compact dtypes: 300 seeds x
    20,000 rollouts held 1 GB as whole int64/float64 arrays with a copy per step. Each step
    draws one uniform per running episode, in row order, for its action, then one each for its
    transition, a block at a time: consecutive ``rng.random`` calls give the numbers one call
    gives, so the draws (and every result) do not depend on the block size."""
    goal_of = _goal_of_state(mdp)
    outcome_of = np.where(goal_of >= 0, goal_of, NONE).astype(np.uint8)
    cap = max_steps or mdp.max_episode_steps or 200
    pi = np.asarray(pi, dtype=np.float64)
    n = pi.shape[0] * n_rollouts
    rng = np.random.default_rng(seed)
    pi_cum = np.cumsum(pi / pi.sum(axis=2, keepdims=True), axis=2)
    pi_cum[..., -1] = 1.0
    rows = np.arange(n, dtype=np.int32 if n * len(OUTCOMES) < 2**31 else np.int64)
    s = np.empty(n, dtype=np.min_scalar_type(mdp.n_states))
    for b in _blocks(n):
        s[b] = np.searchsorted(mdp.start_cumulative, rng.random(b.stop - b.start), side="right")
    ret = np.zeros(n) if with_returns else None
    for step in range(cap):
        if rows.size == 0:
            return
        check(cancel)
        a = np.empty(rows.size, dtype=np.min_scalar_type(mdp.n_actions))
        for b in _blocks(rows.size):
            a[b] = _sample(pi_cum[rows[b] // n_rollouts, s[b]], rng)
        done = np.empty(rows.size, dtype=bool)
        for b in _blocks(rows.size):
            sb, ab = s[b], a[b]
            k = _sample(mdp.prob_cumulative[sb, ab], rng)
            if ret is not None:
                ret[b] += mdp.reward[sb, ab, k]
            done[b] = mdp.terminated[sb, ab, k]
            s[b] = mdp.next_state[sb, ab, k]
        yield rows[done], outcome_of[s[done]], step + 1, None if ret is None else ret[done]
        running = ~done
        rows, s = rows[running], s[running]
        ret = None if ret is None else ret[running]
    if rows.size:
        yield rows, NONE, cap, ret


def _blocks(n: int) -> Iterator[slice]:
    """Slices of at most SIM_BLOCK covering range(n)."""
    return (slice(lo, min(n, lo + SIM_BLOCK)) for lo in range(0, n, SIM_BLOCK))


def _sample(cumulative: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of ``cumulative`` (rows of cumulative probabilities), from one uniform each."""
    u = rng.random(cumulative.shape[0])
    return np.minimum((u[:, None] >= cumulative).sum(axis=1), cumulative.shape[1] - 1)


def policy_outcomes(
    mdp: TabularMDP,
    pi: np.ndarray,
    horizon: int,
    rewards: np.ndarray | None = None,
    cancel: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exactly, for each policy ``pi[n, S, A]`` run from the start for at most ``horizon`` steps:
    expected undiscounted return float[n], expected length float[n], and the probability of
    ending at each of :data:`OUTCOMES` float[n, 5] ("none": still going at the cap).

    A forward pass of the state distribution (stopped once less than 1e-12 of it is left), so
    policies that may never end (a greedy loop) are fine, unlike :func:`rlinf.core.exact.evaluate`.
    ``rewards`` (float[S, A, K, n], policies last; default ``mdp.reward`` for all): a reward table
    per policy, for worlds that differ only in what they pay (the fine-tuning variants), in one pass.
    ``cancel``: Cancelled once ``cancel[0]`` is set, checked every step (a pass over 12,000 lanes of
    the 21×21 world takes seconds) (:mod:`rlinf.core.cancel`).
    """
    pi = np.asarray(pi, dtype=np.float64)
    goal_of = _goal_of_state(mdp)
    outcome = np.where(goal_of[mdp.next_state] >= 0, goal_of[mdp.next_state], NONE)
    n = pi.shape[0]
    reward = mdp.reward.astype(np.float64)
    lanes = np.broadcast_to(reward[..., None], (*reward.shape, n)) if rewards is None else rewards
    ret, length, ends = np.zeros(n), np.zeros(n), np.zeros((n, len(OUTCOMES)))
    done = _forward(
        np.ascontiguousarray(pi.transpose(1, 2, 0)),
        mdp.prob,
        mdp.next_state,
        np.ascontiguousarray(lanes),
        mdp.terminated.astype(np.bool_),
        outcome,
        mdp.start,
        int(horizon),
        ret,
        length,
        ends,
        np.zeros(1, dtype=np.uint8) if cancel is None else cancel,
    )
    if not done:
        raise Cancelled("the job was cancelled")
    return ret, length, ends


@nb.njit(cache=True, nogil=True)
def _forward(pi, prob, next_state, reward, terminated, outcome, start, horizon, out_ret, out_len, out_ends, cancel):
    """policy_outcomes' loop: push every policy's state distribution through the sparse model side
    by side (``pi[S, A, n]``, ``reward[S, A, K, n]``: the policies are the innermost, contiguous
    axis, so each transition updates all of them in one vectorised pass). Each policy sums its
    terms in the order a one-policy loop over (step, s, a, k) would, and stops at its own step;
    once half the policies have stopped, the rest are packed into narrower arrays. A state whose
    four moves each have one sure successor, not terminal and paying every policy the same
    (:func:`_plain_states`), does its four moves in one pass over the policies, in that order.
    False (the outputs incomplete) if ``cancel[0]`` was set before the last step."""
    n_s, n_a, n = pi.shape
    n_k = prob.shape[2]
    plain, to, pays = _plain_states(prob, next_state, reward, terminated, n_a)
    ids = np.arange(n)  # lane -> policy
    d, nd = np.zeros((n_s, n)), np.zeros((n_s, n))
    occupied, reached = start != 0.0, np.zeros(n_s, dtype=np.bool_)
    for s in range(n_s):
        d[s, :] = start[s]
    ret, ends = np.zeros(n), np.zeros((out_ends.shape[1], n))
    alive = np.ones(n, dtype=np.bool_)
    mass = np.zeros(n)
    left = n
    for step in range(horizon + 1):
        if cancel[0]:
            return False
        m = ids.size
        mass[:m] = 0.0
        for s in range(n_s):  # every lane's mass, summed over s in order
            for i in range(m):
                mass[i] += d[s, i]
        for i in range(m):
            if alive[i]:
                if mass[i] < 1e-12 or step == horizon:  # this policy is done: keep its sums
                    alive[i] = False
                    left -= 1
                    out_ret[ids[i]] = ret[i]
                    out_ends[ids[i], :] = ends[:, i]
                    out_ends[ids[i], NONE] += mass[i]
                else:
                    out_len[ids[i]] += mass[i]
        if left == 0:
            return True
        if 2 * left <= ids.size and ids.size >= 16:  # pack the running lanes
            keep = np.flatnonzero(alive)
            ids, alive = ids[keep], alive[keep]
            pi, reward = np.ascontiguousarray(pi[:, :, keep]), np.ascontiguousarray(reward[:, :, :, keep])
            d, nd = np.ascontiguousarray(d[:, keep]), np.zeros((n_s, keep.size))
            ret, ends = ret[keep], np.ascontiguousarray(ends[:, keep])
        m = ids.size
        nd[:] = 0.0
        reached[:] = False
        for s in range(n_s):
            if not occupied[s]:
                continue
            if plain[s]:  # p·1.0 == p: the same sums as the loop below, four moves at a time
                t0, t1, t2, t3 = to[s, 0], to[s, 1], to[s, 2], to[s, 3]
                r0, r1, r2, r3 = pays[s, 0], pays[s, 1], pays[s, 2], pays[s, 3]
                reached[t0] = reached[t1] = reached[t2] = reached[t3] = True
                for i in range(m):
                    here = d[s, i]
                    p0, p1, p2, p3 = here * pi[s, 0, i], here * pi[s, 1, i], here * pi[s, 2, i], here * pi[s, 3, i]
                    acc = ret[i] + p0 * r0
                    nd[t0, i] += p0
                    acc += p1 * r1
                    nd[t1, i] += p1
                    acc += p2 * r2
                    nd[t2, i] += p2
                    ret[i] = acc + p3 * r3
                    nd[t3, i] += p3
                continue
            for a in range(n_a):
                for k in range(n_k):
                    pk = prob[s, a, k]
                    if pk == 0.0:
                        continue
                    if terminated[s, a, k]:
                        e = outcome[s, a, k]
                        for i in range(m):
                            p = d[s, i] * pi[s, a, i] * pk
                            ret[i] += p * reward[s, a, k, i]
                            ends[e, i] += p
                    else:
                        s2 = next_state[s, a, k]
                        reached[s2] = True
                        for i in range(m):
                            p = d[s, i] * pi[s, a, i] * pk
                            ret[i] += p * reward[s, a, k, i]
                            nd[s2, i] += p
        d, nd = nd, d
        occupied, reached = reached, occupied
    return True


@nb.njit(cache=True, nogil=True)
def _plain_states(prob, next_state, reward, terminated, n_a):
    """bool[S]: states whose 4 moves each go to one state for sure, not ending the episode and
    paying every policy alike; with each move's successor int[S, 4] and reward float[S, 4]."""
    n_s, _, n_k = prob.shape
    plain = np.zeros(n_s, dtype=np.bool_)
    to, pays = np.zeros((n_s, 4), dtype=np.int64), np.zeros((n_s, 4))
    if n_a != 4 or reward.shape[3] == 0:
        return plain, to, pays
    for s in range(n_s):
        ok = True
        for a in range(4):
            hits = 0
            for k in range(n_k):
                if prob[s, a, k] == 0.0:
                    continue
                hits += 1
                lanes = reward[s, a, k]
                ok = ok and prob[s, a, k] == 1.0 and not terminated[s, a, k] and (lanes == lanes[0]).all()
                to[s, a], pays[s, a] = next_state[s, a, k], lanes[0]
            ok = ok and hits == 1
        plain[s] = ok
    return plain, to, pays


def _goal_of_state(mdp: TabularMDP) -> np.ndarray:
    """int[S]: the goal index of each state (-1 for non-goals); ValueError if not a MultiGoal world."""
    grid = mdp.grid
    if grid is None or grid.shape[0] != grid.shape[1] or len(grid.goals) != len(GOAL_NAMES):
        raise BadValue(f"{mdp.env_id} is not a multi-goal world: it needs a square grid with four goals")
    size = grid.shape[0]
    out = np.full(mdp.n_states, -1, dtype=np.int64)
    for s in grid.goals:
        g = goal_index(s, size)
        if g is None:
            raise BadValue(f"{mdp.env_id} is not a multi-goal world: goal {s} is not an edge midpoint")
        out[s] = g
    return out


# -- the experiments' configuration -----------------------------------------------------------


_TRAIN = TrainConfig()
"""The training defaults the study's settings share (rlinf.core.config, declared once)."""


@dataclass(frozen=True)
class MultiGoalConfig:
    """Both experiments' parameters. Defaults: the study's learner (α 0.8, γ 0.95, ε 0.9 falling
    by 0.001 an episode to 0.1) pretrained for 500 episodes, by when Q-learning has converged on
    the 9×9 world; soft agents at β = 2: on the one-goal variant (9×9, γ 0.95) the exact soft-optimal
    policy's expected episode is 22.1 steps long at β = 1 and 4.3 at β = 2, against 4 for the
    hard-optimal policy (:func:`rlinf.core.exact.evaluate`; tests/study/test_multigoal.py measures it)."""

    seeds: int = 8
    """Seeds per agent K: seeds S, S+1, ..., S+K-1."""
    seed: int = 0
    """First seed S."""
    size: int = MULTIGOAL_SIZE
    """Side of the square world (15 or 21 make exploring from scratch harder)."""
    pretrain_episodes: int = 500
    """Episodes on MultiGoal with every goal paying."""
    beta: float = 2.0
    """β of the soft agents (reward scale / inverse temperature)."""
    alpha: float = _TRAIN.alpha
    """Step size."""
    gamma: float = _TRAIN.gamma
    """Discount."""
    eps_start: float = _TRAIN.eps_start
    """Pretraining ε at episode 0 (the study's)."""
    eps_end: float = _TRAIN.eps_end
    """Pretraining ε floor (the study's)."""
    eps_decay: float = _TRAIN.eps_decay
    """Pretraining ε decrease per episode (the study's)."""
    hard_policy: str = "argmax"
    """How hard agents act without exploration: argmax = Table 3.1's deterministic greedy policy,
    first index on ties; split = ties split evenly."""
    perturb: float = 0.0
    """Pretraining world: each goal pays 10 + U(−perturb, perturb), drawn once from the first seed,
    so no two goals tie exactly (0: exact ties)."""
    n_rollouts: int = 100
    """Rollouts per seed when counting goals."""
    goal: str = "north"
    """The only goal that pays on the fine-tuning variant."""
    finetune_episodes: int = 300
    """Fine-tuning (and from-scratch) episodes on the variant."""
    finetune_eps: float = 0.1
    """Fine-tuning ε, constant and the same for every condition (the study's floor: a schedule
    restarting at 0.9 would replace the pretrained behaviour by a random walk)."""
    threshold: float = 0.9
    """A fine-tuned policy has reached its task when its exact expected return is within
    (1 − threshold)·|optimum| of the optimum of its own learner (hard or soft) on the variant."""
    hold: int = 10
    """... and stays there for this many consecutive evaluations ("reached and held")."""

    def validate(self) -> MultiGoalConfig:
        """Raise ConfigError naming the first bad field; return self."""
        _check(1 <= self.seeds <= MAX_SEEDS, f"seeds must be in {RANGES['seeds']}, got {self.seeds}")
        _check(0 <= self.seed <= MAX_SEED, f"seed must be in {RANGES['seed']}, got {self.seed}")
        _check(
            self.seed + self.seeds - 1 <= MAX_SEED,
            f"seed + seeds - 1 (the last seed) must be at most {MAX_SEED}, got {self.seed + self.seeds - 1}",
        )
        _check(
            isinstance(self.size, int) and 5 <= self.size <= MAX_SIZE and self.size % 2 == 1,
            f"size must be {SIZE_RANGE}, got {self.size}",
        )
        for name, value in (
            ("pretrain episodes", self.pretrain_episodes),
            ("episodes", self.finetune_episodes),
            ("rollouts", self.n_rollouts),
        ):
            _check(1 <= value <= MAX_EPISODES, f"{name} must be in {RANGES['episodes']}, got {value}")
            _check(
                self.seeds * value <= MAX_SEED_EPISODES,  # the records are kept in memory
                f"seeds x {name} must be at most {MAX_SEED_EPISODES:,}, got {self.seeds * value:,}",
            )
        check_beta(self.beta)
        _check(0 < self.alpha <= 1, f"alpha must be in (0, 1], got {self.alpha}")
        _check(0 <= self.gamma <= 1, f"gamma must be in [0, 1], got {self.gamma}")
        for name in ("eps_start", "eps_end", "finetune_eps"):
            value = getattr(self, name)
            _check(0 <= value <= 1, f"{name.replace('_', '-')} must be in [0, 1], got {value}")
        _check(self.eps_decay >= 0 and math.isfinite(self.eps_decay), f"eps-decay must be >= 0, got {self.eps_decay}")
        _check(
            self.hard_policy in HARD_POLICIES,
            f"unknown hard policy {self.hard_policy!r}: choose one of {', '.join(HARD_POLICIES)}",
        )
        _check(
            0 <= self.perturb < MULTIGOAL_GOAL_REWARD and math.isfinite(self.perturb),
            f"perturb must be in [0, {MULTIGOAL_GOAL_REWARD:g}), got {self.perturb}",
        )
        _check(0 < self.threshold <= 1, f"threshold must be in (0, 1], got {self.threshold}")
        _check(self.hold >= 1, f"hold must be >= 1, got {self.hold}")
        _check(self.goal in GOAL_NAMES, f"unknown goal {self.goal!r}: choose one of {', '.join(GOAL_NAMES)}")
        return self

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))

    def goal_rewards(self) -> tuple[float, ...]:
        """What each goal pays in the pretraining world: 10, plus this run's perturbation."""
        u = np.random.default_rng(self.seed + PERTURB_STREAM).uniform(-1.0, 1.0, len(GOAL_NAMES))
        return tuple(float(MULTIGOAL_GOAL_REWARD + self.perturb * x) for x in u)

    def pretrain_mdp(self) -> TabularMDP:
        """The pretraining world's model: every goal pays (perturbed by ``perturb``)."""
        return compile_env(make_env(ENV_ID, size=self.size, goal_rewards=self.goal_rewards()))

    def pretrain_hyper(self, agent: str, mdp: TabularMDP) -> Hyper:
        return Hyper(
            ALGO[agent],
            self.alpha,
            self.gamma,
            self.beta,
            self.eps_start,
            self.eps_end,
            self.eps_decay,
            mdp.max_episode_steps or 200,
        )


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def variant_mdp(goal: str, size: int = MULTIGOAL_SIZE) -> TabularMDP:
    """MultiGoal where only ``goal`` pays +10; the other goals still end the episode, paying 0."""
    if goal not in GOAL_NAMES:
        raise ConfigError(f"unknown goal {goal!r}: choose one of {', '.join(GOAL_NAMES)}")
    rewards = tuple(MULTIGOAL_GOAL_REWARD if name == goal else 0.0 for name in GOAL_NAMES)
    return compile_env(make_env(ENV_ID, size=size, goal_rewards=rewards))


# -- pretraining ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pretrained:
    """Hard and soft agents trained on MultiGoal with every goal paying."""

    config: MultiGoalConfig
    mdp: TabularMDP
    states: dict[str, AgentState]
    """"hard" / "soft" -> learner state after pretraining (q is [n_seeds, S, A])."""
    histories: dict[str, History]

    def policy(self, agent: str) -> np.ndarray:
        """float[n_seeds, S, A]: each seed's policy without exploration (hard: ``config.hard_policy``)."""
        return policy_of(self.states[agent].q, agent == "soft", self.config.hard_policy)


def pretrain(
    config: MultiGoalConfig,
    chunk: int = 100,
    *,
    ray_address: str | None = None,
    on_progress: Progress | None = None,
    cancel: np.ndarray | None = None,
) -> Pretrained:
    """Train hard and soft agents for ``config.pretrain_episodes`` on ``config.pretrain_mdp()``.

    ``ray_address``: each (agent, seed block) is a Ray task (:mod:`rlinf.study.distributed`);
    the result is the local one bit for bit. ``on_progress(done, total)`` counts cells as they finish
    (False: Cancelled).
    ``cancel`` (local training only): Cancelled once ``cancel[0]`` is set (:mod:`rlinf.core.cancel`)."""
    config.validate()
    mdp = config.pretrain_mdp()
    cells = [(config, agent, seeds, chunk) for agent in AGENTS for seeds in cell_seeds(config.seed_list, ray_address)]
    if ray_address is None:
        trained = []
        for cell in cells:
            trained.append(pretrain_cell(cell, cancel))
            advance(on_progress, len(trained), len(cells))
    else:
        trained = ray_map(pretrain_cell, cells, address=ray_address, on_progress=on_progress)
    states, histories = {}, {}
    for agent in AGENTS:
        parts = [t for cell, t in zip(cells, trained) if cell[1] == agent]
        states[agent] = AgentState(
            *(np.concatenate([getattr(s, f) for s, _ in parts]) for f in ("q", "rng", "visits")),
            episode=parts[0][0].episode,
        )
        history = History(config.seeds, config.pretrain_episodes)
        for k in range(len(parts[0][1])):
            history.append(stack_chunks([c[k] for _, c in parts]), config.pretrain_hyper(agent, mdp), 0)
        histories[agent] = history
    return Pretrained(config, mdp, states, histories)


def pretrain_cell(
    cell: tuple[MultiGoalConfig, str, list[int], int], cancel: np.ndarray | None = None
) -> tuple[AgentState, list[ChunkResult]]:
    """One agent's pretraining of some seeds (``(config, agent, seeds, chunk)``), in chunks of
    ``chunk`` episodes: its final state and the chunks. Seeds train independently, so any
    split of the seeds gives the same rows."""
    config, agent, seeds, chunk = cell
    mdp = config.pretrain_mdp()
    hyper = config.pretrain_hyper(agent, mdp)
    state = AgentState.fresh(mdp, seeds)
    chunks = []
    while state.episode < config.pretrain_episodes:
        check(cancel)
        chunks.append(
            finished(train_chunk(mdp, state, hyper, min(chunk, config.pretrain_episodes - state.episode), cancel))
        )
    return state, chunks
