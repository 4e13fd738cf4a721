"""Multi-goal exploration and fine-tuning, the study's §4 claims put to the test on MultiGoal.

Two experiments on ``rlinf/MultiGoal-v0`` (start in the centre, four equally paying goals):

* **goals**: train hard (Q-learning) and soft agents over seeds, then count which goal each
  rollout of the policy without exploration reaches — "soft covers every mode, hard commits
  to one" seen or refuted.
* **fine-tuning**: pretrain hard and soft agents with every goal paying, then train on a
  variant where only one goal pays (the others still end the episode, with no reward),
  starting from the pretrained Q, against training from scratch on the variant.

The policy without exploration is greedy with ties split at random (hard) or softmax(Q)
(soft, Q in the study's β-scaled units). Fine-tuning progress is measured on that policy's
*exact* expected return after each episode (:func:`policy_outcomes`), so the curves say what
the agent has learned, not how much its ε-exploration costs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np

from rlinf.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.config import ConfigError
from rlinf.envs import GOAL_NAMES, MULTIGOAL_GOAL_REWARD, goal_index
from rlinf.exact import evaluate, solve
from rlinf.history import History
from rlinf.mdp import TabularMDP, compile_env, make_env
from rlinf.policy import entropy, greedy_policy, softmax_policy
from rlinf.rng import seed_state

ENV_ID = "rlinf/MultiGoal-v0"
OUTCOMES = (*GOAL_NAMES, "none")
"""Where a rollout can end: one of the four goals, or "none" when the step cap cut it."""
NONE = len(GOAL_NAMES)
"""Index of "none" in :data:`OUTCOMES`."""
AGENTS = ("hard", "soft")
"""Q-learning and soft Q-learning."""
CONDITIONS = ("hard-pretrained", "soft-pretrained", "hard-scratch", "soft-scratch")
"""The four fine-tuning conditions, in the order curves and tables show them."""
_ALGO = {"hard": "q", "soft": "soft"}
FINETUNE_STREAM = 1_000_003
"""Fine-tuning seed ``s`` draws from stream ``seed_state(s + FINETUNE_STREAM)``: a stream
fresh from pretraining's, shared by the pretrained and scratch runs of that seed."""

FINETUNE_COLUMNS = ("condition", "seed", "episode", "return", "length", "eval_return", "p_goal")
"""Fine-tuning CSV, one row per (condition, seed, episode): ``return``/``length`` of the
training episode (with ε-exploration); ``eval_return`` the exact expected return of the policy
without exploration after that episode; ``p_goal`` its probability of ending at the paying goal."""
GOALS_COLUMNS = ("agent", "seed", "rollout", "goal", "return", "length")
"""Goals CSV, one row per (agent, seed, rollout) of the policy without exploration: ``goal`` is
one of :data:`OUTCOMES` ("none": cut at the step cap)."""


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


def policy_of(q: np.ndarray, soft: bool) -> np.ndarray:
    """The policy without exploration: softmax(Q) for soft agents, greedy (ties split) for hard."""
    return softmax_policy(q) if soft else greedy_policy(q)


def rollouts(mdp: TabularMDP, pi: np.ndarray, n_rollouts: int, *, seed: int = 0, max_steps: int | None = None) -> Rollouts:
    """``n_rollouts`` episodes of each seed's policy ``pi[n_seeds, S, A]``, simulated side by side."""
    goal_of = _goal_of_state(mdp)
    cap = max_steps or mdp.max_episode_steps or 200
    pi = np.asarray(pi, dtype=np.float64)
    n_seeds = pi.shape[0]
    rng = np.random.default_rng(seed)
    pi_cum = np.cumsum(pi / pi.sum(axis=2, keepdims=True), axis=2)
    pi_cum[..., -1] = 1.0
    prob_cum = mdp.prob_cumulative
    seeds = np.repeat(np.arange(n_seeds), n_rollouts)
    s = np.searchsorted(mdp.start_cumulative, rng.random(seeds.size), side="right")
    alive = np.ones(seeds.size, dtype=bool)
    returns = np.zeros(seeds.size)
    lengths = np.zeros(seeds.size, dtype=np.int64)
    goal = np.full(seeds.size, NONE, dtype=np.int64)
    for _ in range(cap):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        a = _sample_rows(pi_cum[seeds[idx], s[idx]], rng)
        k = _sample_rows(prob_cum[s[idx], a], rng)
        s2 = mdp.next_state[s[idx], a, k]
        returns[idx] += mdp.reward[s[idx], a, k]
        lengths[idx] += 1
        done = mdp.terminated[s[idx], a, k]
        goal[idx[done]] = np.where(goal_of[s2[done]] >= 0, goal_of[s2[done]], NONE)
        s[idx] = s2
        alive[idx[done]] = False
    shape = (n_seeds, n_rollouts)
    return Rollouts(goal.reshape(shape), returns.reshape(shape), lengths.reshape(shape))


def goal_counts(mdp: TabularMDP, q_per_seed: np.ndarray, soft: bool, beta: float, n_rollouts: int, seed: int = 0) -> np.ndarray:
    """int[n_seeds, 5]: how many of ``n_rollouts`` rollouts of each seed's policy without
    exploration end at each of :data:`OUTCOMES`. ``beta`` is unused: soft Q is already β-scaled,
    softmax(Q) is the policy; it is taken so callers pass an agent's parameters unchanged."""
    del beta
    return rollouts(mdp, policy_of(q_per_seed, soft), n_rollouts, seed=seed).counts()


def distinct_goals(counts: np.ndarray) -> np.ndarray:
    """int[n_seeds]: how many of the four goals at least one rollout reached."""
    return (np.asarray(counts)[:, :NONE] > 0).sum(axis=1)


def goal_entropy(counts: np.ndarray) -> np.ndarray:
    """float[n_seeds]: entropy (nats) of the share of rollouts ending at each goal (ln 4 = even)."""
    c = np.asarray(counts, dtype=np.float64)[:, :NONE]
    share = c / np.maximum(c.sum(axis=1, keepdims=True), 1)
    return entropy(share)


def start_ties(mdp: TabularMDP, q_per_seed: np.ndarray) -> np.ndarray:
    """int[n_seeds]: how many actions share the maximal Q at the most likely start state. A
    greedy policy that breaks ties at random splits its rollouts over the tied moves."""
    q = np.asarray(q_per_seed)[:, int(np.argmax(mdp.start))]
    return (q == q.max(axis=1, keepdims=True)).sum(axis=1)


def policy_outcomes(mdp: TabularMDP, pi: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exactly, for each policy ``pi[n, S, A]`` run from the start for at most ``horizon`` steps:
    expected undiscounted return float[n], expected length float[n], and the probability of
    ending at each of :data:`OUTCOMES` float[n, 5] ("none": still going at the cap).

    A forward pass of the state distribution (stopped once less than 1e-12 of it is left), so
    policies that may never end (a greedy loop) are fine, unlike :func:`rlinf.exact.evaluate`.
    """
    pi = np.ascontiguousarray(pi, dtype=np.float64)
    goal_of = _goal_of_state(mdp)
    outcome = np.where(goal_of[mdp.next_state] >= 0, goal_of[mdp.next_state], NONE)
    n = pi.shape[0]
    ret, length, ends = np.zeros(n), np.zeros(n), np.zeros((n, len(OUTCOMES)))
    _forward(pi, mdp.prob, mdp.next_state, mdp.reward.astype(np.float64), mdp.terminated.astype(np.bool_),
             outcome, mdp.start, int(horizon), ret, length, ends)  # fmt: skip
    return ret, length, ends


@nb.njit(cache=True, nogil=True)
def _forward(pi, prob, next_state, reward, terminated, outcome, start, horizon, out_ret, out_len, out_ends):
    """policy_outcomes' loop: push each policy's state distribution through the sparse model."""
    n, n_s, n_a = pi.shape
    n_k = prob.shape[2]
    for i in range(n):
        d = start.copy()
        nd = np.zeros(n_s)
        for _ in range(horizon):
            mass = d.sum()
            if mass < 1e-12:
                break
            out_len[i] += mass
            nd[:] = 0.0
            for s in range(n_s):
                if d[s] == 0.0:
                    continue
                for a in range(n_a):
                    w = d[s] * pi[i, s, a]
                    if w == 0.0:
                        continue
                    for k in range(n_k):
                        p = w * prob[s, a, k]
                        if p == 0.0:
                            continue
                        out_ret[i] += p * reward[s, a, k]
                        if terminated[s, a, k]:
                            out_ends[i, outcome[s, a, k]] += p
                        else:
                            nd[next_state[s, a, k]] += p
            d, nd = nd, d
        out_ends[i, NONE] += d.sum()


def _goal_of_state(mdp: TabularMDP) -> np.ndarray:
    """int[S]: the goal index of each state (-1 for non-goals); ValueError if not a MultiGoal world."""
    grid = mdp.grid
    if grid is None or grid.shape[0] != grid.shape[1] or len(grid.goals) != len(GOAL_NAMES):
        raise ValueError(f"{mdp.env_id} is not a multi-goal world: it needs a square grid with four goals")
    size = grid.shape[0]
    out = np.full(mdp.n_states, -1, dtype=np.int64)
    for s in grid.goals:
        g = goal_index(s, size)
        if g is None:
            raise ValueError(f"{mdp.env_id} is not a multi-goal world: goal {s} is not an edge midpoint")
        out[s] = g
    return out


def _sample_rows(cum: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of cumulative probabilities ``cum[m, n]``."""
    u = rng.random(cum.shape[0])
    return np.minimum((u[:, None] >= cum).sum(axis=1), cum.shape[1] - 1)


# -- the experiments' configuration -----------------------------------------------------------


@dataclass(frozen=True)
class MultiGoalConfig:
    """Both experiments' parameters. Defaults: the study's learner (α 0.8, γ 0.95, ε 0.9 falling
    by 0.001 an episode to 0.1) pretrained for 500 episodes, by when Q-learning has converged on
    the 9×9 world; soft agents at β = 2, the smallest of β = 1, 2, 5 whose exact soft-optimal
    policy clears the 90% threshold on every variant (β = 1 wanders: its soft-optimal episode is
    13 steps long against 4)."""

    seeds: int = 8
    """Seeds per agent; seeds are seed, seed+1, ..., seed+seeds-1."""
    seed: int = 0
    """First seed."""
    pretrain_episodes: int = 500
    """Episodes on MultiGoal with every goal paying."""
    beta: float = 2.0
    """β of the soft agents (reward scale / inverse temperature)."""
    alpha: float = 0.8
    """Step size."""
    gamma: float = 0.95
    """Discount."""
    eps_start: float = 0.9
    """Pretraining ε at episode 0 (the study's)."""
    eps_end: float = 0.1
    """Pretraining ε floor (the study's)."""
    eps_decay: float = 0.001
    """Pretraining ε decrease per episode (the study's)."""
    n_rollouts: int = 100
    """Rollouts per seed when counting goals."""
    goal: str = "north"
    """Fine-tuning: the only goal that pays on the variant."""
    finetune_episodes: int = 300
    """Fine-tuning (and from-scratch) episodes on the variant."""
    finetune_eps: float = 0.1
    """Fine-tuning ε, constant and the same for all four conditions: the study's floor. A
    schedule restarting at 0.9 would replace the pretrained behaviour by a random walk."""
    threshold: float = 0.9
    """Episodes-to-threshold: the first episode after which the policy without exploration's
    expected return is at least this fraction of the exact optimum on the variant."""

    def validate(self) -> "MultiGoalConfig":
        """Raise ConfigError naming the first bad field; return self."""
        _check(self.seeds >= 1, f"seeds must be >= 1, got {self.seeds}")
        _check(self.seed >= 0, f"seed must be >= 0, got {self.seed}")
        _check(self.pretrain_episodes >= 1, f"pretrain episodes must be >= 1, got {self.pretrain_episodes}")
        _check(self.finetune_episodes >= 1, f"episodes must be >= 1, got {self.finetune_episodes}")
        _check(self.n_rollouts >= 1, f"rollouts must be >= 1, got {self.n_rollouts}")
        _check(self.beta > 0 and math.isfinite(self.beta), f"beta must be > 0, got {self.beta}")
        _check(0 < self.alpha <= 1, f"alpha must be in (0, 1], got {self.alpha}")
        _check(0 <= self.gamma <= 1, f"gamma must be in [0, 1], got {self.gamma}")
        for name in ("eps_start", "eps_end", "finetune_eps"):
            value = getattr(self, name)
            _check(0 <= value <= 1, f"{name.replace('_', '-')} must be in [0, 1], got {value}")
        _check(self.eps_decay >= 0 and math.isfinite(self.eps_decay), f"eps-decay must be >= 0, got {self.eps_decay}")
        _check(0 < self.threshold <= 1, f"threshold must be in (0, 1], got {self.threshold}")
        _check(self.goal in GOAL_NAMES, f"unknown goal {self.goal!r}: choose one of {', '.join(GOAL_NAMES)}")
        return self

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))

    def pretrain_hyper(self, agent: str, mdp: TabularMDP) -> Hyper:
        return Hyper(_ALGO[agent], self.alpha, self.gamma, self.beta, self.eps_start, self.eps_end,
                     self.eps_decay, mdp.max_episode_steps or 200)  # fmt: skip

    def finetune_hyper(self, agent: str, mdp: TabularMDP) -> Hyper:
        eps = self.finetune_eps
        return Hyper(_ALGO[agent], self.alpha, self.gamma, self.beta, eps, eps, 0.0, mdp.max_episode_steps or 200)


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def variant_mdp(goal: str) -> TabularMDP:
    """MultiGoal where only ``goal`` pays +10; the other goals still end the episode, paying 0."""
    if goal not in GOAL_NAMES:
        raise ConfigError(f"unknown goal {goal!r}: choose one of {', '.join(GOAL_NAMES)}")
    rewards = tuple(MULTIGOAL_GOAL_REWARD if name == goal else 0.0 for name in GOAL_NAMES)
    return compile_env(make_env(ENV_ID, goal_rewards=rewards))


# -- experiment 1: which goals do hard and soft agents reach? --------------------------------


@dataclass(frozen=True)
class Pretrained:
    """Hard and soft agents trained on MultiGoal with every goal paying."""

    config: MultiGoalConfig
    mdp: TabularMDP
    states: dict[str, AgentState]
    """"hard" / "soft" -> learner state after pretraining (q is [n_seeds, S, A])."""
    histories: dict[str, History]


def pretrain(config: MultiGoalConfig, mdp: TabularMDP | None = None, chunk: int = 100) -> Pretrained:
    """Train hard and soft agents for ``config.pretrain_episodes`` on ``mdp`` (MultiGoal by default)."""
    config.validate()
    mdp = mdp or compile_env(ENV_ID)
    states, histories = {}, {}
    for agent in AGENTS:
        hyper = config.pretrain_hyper(agent, mdp)
        state = AgentState.fresh(mdp, config.seed_list)
        history = History(config.seeds, config.pretrain_episodes)
        while state.episode < config.pretrain_episodes:
            history.append(train_chunk(mdp, state, hyper, min(chunk, config.pretrain_episodes - state.episode)), hyper, 0)
        states[agent], histories[agent] = state, history
    return Pretrained(config, mdp, states, histories)


@dataclass(frozen=True)
class GoalsResult:
    """Which goal each rollout of each pretrained agent reached."""

    pretrained: Pretrained
    rollouts: dict[str, Rollouts]

    def counts(self, agent: str) -> np.ndarray:
        return self.rollouts[agent].counts()

    def summary(self) -> dict[str, dict[str, float]]:
        """Per agent: mean distinct goals per seed, seeds using >= 2 goals, goal entropy, share cut."""
        out = {}
        for agent in AGENTS:
            c = self.counts(agent)
            out[agent] = {
                "distinct_goals": float(distinct_goals(c).mean()),
                "seeds_multi_goal": int((distinct_goals(c) >= 2).sum()),
                "goal_entropy": float(goal_entropy(c).mean()),
                "share_none": float(c[:, NONE].sum() / c.sum()),
                "mean_length": float(self.rollouts[agent].lengths.mean()),
                "seeds_tied_at_start": int((start_ties(self.pretrained.mdp, self.pretrained.states[agent].q) > 1).sum()),
            }
        return out

    def table(self) -> dict[str, np.ndarray]:
        """GOALS_COLUMNS rows."""
        parts = []
        seeds = np.asarray(self.pretrained.config.seed_list)
        for agent in AGENTS:
            r = self.rollouts[agent]
            n_seeds, n = r.goal.shape
            parts.append({
                "agent": np.full(n_seeds * n, agent, dtype=object),
                "seed": np.repeat(seeds, n),
                "rollout": np.tile(np.arange(n), n_seeds),
                "goal": np.asarray(OUTCOMES, dtype=object)[r.goal.ravel()],
                "return": r.returns.ravel(),
                "length": r.lengths.ravel(),
            })  # fmt: skip
        return {c: np.concatenate([p[c] for p in parts]) for c in GOALS_COLUMNS}


def goals_experiment(config: MultiGoalConfig, pretrained: Pretrained | None = None) -> GoalsResult:
    """Pretrain (unless given) and roll out each agent's policy without exploration."""
    pre = pretrained or pretrain(config)
    result = {}
    for i, agent in enumerate(AGENTS):
        pi = policy_of(pre.states[agent].q, agent == "soft")
        result[agent] = rollouts(pre.mdp, pi, config.n_rollouts, seed=config.seed * 7919 + i)
    return GoalsResult(pre, result)


# -- experiment 2: fine-tuning on a variant where only one goal pays -------------------------


@dataclass(frozen=True)
class FinetuneResult:
    """Learning curves and episodes-to-threshold of the four conditions on the variant."""

    config: MultiGoalConfig
    pretrained: Pretrained
    variant: TabularMDP
    optimum: float
    """Expected return of the exact hard-optimal policy on the variant."""
    soft_optimum: float
    """Expected return of the exact soft-optimal policy at the config's β on the variant."""
    training: dict[str, History]
    """Condition -> the training episodes (with ε-exploration)."""
    evaluation: dict[str, History]
    """Condition -> a History whose ``returns`` are the exact expected returns of the policy
    without exploration after each episode (its other fields are zero)."""
    p_goal: dict[str, np.ndarray]
    """Condition -> float[n_seeds, episodes]: P(ending at the paying goal) after each episode."""
    initial: dict[str, np.ndarray]
    """Condition -> float[n_seeds]: the expected return before any fine-tuning episode."""

    @property
    def threshold_return(self) -> float:
        return self.config.threshold * self.optimum

    def episodes_to_threshold(self) -> dict[str, np.ndarray]:
        """Condition -> float[n_seeds]: episodes trained until the policy without exploration first
        reaches the threshold return (0: already before fine-tuning; NaN: never)."""
        out = {}
        for cond in CONDITIONS:
            curve = self.evaluation[cond].returns[:, : self.evaluation[cond].n]
            hit = curve >= self.threshold_return - 1e-9
            first = np.where(hit.any(axis=1), hit.argmax(axis=1) + 1.0, np.nan)
            out[cond] = np.where(self.initial[cond] >= self.threshold_return - 1e-9, 0.0, first)
        return out

    def summary(self) -> dict[str, dict[str, float]]:
        """Per condition: seeds that reached the threshold, mean and median episodes among them,
        mean expected return before and after fine-tuning, final P(paying goal)."""
        ett = self.episodes_to_threshold()
        out = {}
        for cond in CONDITIONS:
            e = ett[cond]
            reached = np.isfinite(e)
            ev = self.evaluation[cond]
            out[cond] = {
                "reached": int(reached.sum()),
                "seeds": int(e.size),
                "mean_episodes": float(e[reached].mean()) if reached.any() else math.nan,
                "median_episodes": float(np.median(e[reached])) if reached.any() else math.nan,
                "initial_return": float(self.initial[cond].mean()),
                "final_return": float(ev.returns[:, ev.n - 1].mean()),
                "final_p_goal": float(self.p_goal[cond][:, -1].mean()),
            }
        return out

    def table(self) -> dict[str, np.ndarray]:
        """FINETUNE_COLUMNS rows, condition-major, then seed, then episode."""
        seeds = np.asarray(self.config.seed_list)
        parts = []
        for cond in CONDITIONS:
            h, ev = self.training[cond], self.evaluation[cond]
            n_seeds, n = h.n_seeds, h.n
            parts.append({
                "condition": np.full(n_seeds * n, cond, dtype=object),
                "seed": np.repeat(seeds, n),
                "episode": np.tile(np.arange(n), n_seeds),
                "return": h.returns[:, :n].ravel(),
                "length": h.lengths[:, :n].ravel(),
                "eval_return": ev.returns[:, :n].ravel(),
                "p_goal": self.p_goal[cond].ravel(),
            })  # fmt: skip
        return {c: np.concatenate([p[c] for p in parts]) for c in FINETUNE_COLUMNS}


def pretrain_finetune(
    config: MultiGoalConfig,
    pretrained: Pretrained | None = None,
    on_progress: Callable[[float], None] | None = None,
) -> FinetuneResult:
    """Pretrain hard and soft agents (unless given), then fine-tune each on the variant where
    only ``config.goal`` pays, beside the same learners from scratch; every condition's policy
    without exploration is evaluated exactly after each episode."""
    config.validate()
    pre = pretrained or pretrain(config)
    variant = variant_mdp(config.goal)
    cap = variant.max_episode_steps or 200
    optimum = _expected_return(variant, solve(variant, "hard", gamma=config.gamma).pi)
    soft_optimum = _expected_return(variant, solve(variant, "soft", beta=config.beta, gamma=config.gamma).pi)
    fresh_rng = np.stack([seed_state(s + FINETUNE_STREAM) for s in config.seed_list])
    states, hypers = {}, {}
    for cond in CONDITIONS:
        agent, start = cond.split("-")
        state = AgentState.fresh(variant, config.seed_list)
        if start == "pretrained":
            state.q = pre.states[agent].q.copy()
        state.rng = fresh_rng.copy()
        states[cond], hypers[cond] = state, config.finetune_hyper(agent, variant)
    goal = GOAL_NAMES.index(config.goal)
    n, n_seeds, n_cond = config.finetune_episodes, config.seeds, len(CONDITIONS)
    training = {c: History(n_seeds, n) for c in CONDITIONS}
    evaluation = {c: History(n_seeds, n) for c in CONDITIONS}
    p_goal = {c: np.zeros((n_seeds, n)) for c in CONDITIONS}

    def measure() -> tuple[np.ndarray, np.ndarray]:
        pi = np.concatenate([policy_of(states[c].q, c.startswith("soft")) for c in CONDITIONS])
        ret, _, ends = policy_outcomes(variant, pi, cap)
        return ret.reshape(n_cond, n_seeds), ends[:, goal].reshape(n_cond, n_seeds)

    initial_ret, _ = measure()
    for e in range(n):
        chunks = {c: train_chunk(variant, states[c], hypers[c], 1) for c in CONDITIONS}
        ret, p = measure()
        for i, c in enumerate(CONDITIONS):
            training[c].append(chunks[c], hypers[c], 0)
            zeros = np.zeros((n_seeds, 1))
            evaluation[c].append(ChunkResult(e, ret[i][:, None], zeros.astype(np.int64), zeros.astype(bool),
                                             zeros, chunks[c].epsilon), hypers[c], 0)  # fmt: skip
            p_goal[c][:, e] = p[i]
        if on_progress is not None and (e + 1) % 10 == 0:
            on_progress((e + 1) / n)
    initial = {c: initial_ret[i] for i, c in enumerate(CONDITIONS)}
    return FinetuneResult(config, pre, variant, optimum, soft_optimum, training, evaluation, p_goal, initial)


def committed_goals(pre: Pretrained, agent: str = "hard", n_rollouts: int = 100, seed: int = 0) -> np.ndarray:
    """int[n_seeds, 5]: goal counts of each pretrained seed's policy without exploration, to show
    which goal it committed to (or that it did not)."""
    return goal_counts(pre.mdp, pre.states[agent].q, agent == "soft", pre.config.beta, n_rollouts, seed)


def _expected_return(mdp: TabularMDP, pi: np.ndarray) -> float:
    ev = evaluate(mdp, pi)
    if ev.expected_return is None:
        ret, _, _ = policy_outcomes(mdp, pi[None], mdp.max_episode_steps or 200)
        return float(ret[0])
    return float(ev.expected_return)

