"""Robustness: agents trained on the deterministic cliff, evaluated exactly on perturbed worlds.

The study claims "better robustness (due to wider coverage of states)" for soft optimality. Here
Q-learning, SARSA and soft Q-learning at several β train with the study's settings (TrainConfig's
defaults) on the registered world, K seeds per block. Each learned Q becomes its policy without
exploration (hard: greedy, ties split evenly or to the first index; soft: softmax of its β-scaled Q)
and is evaluated *exactly* (rlinf.core.chain) on every perturbed world of rlinf.core.perturb, beside
that world's own optimum (value iteration), so each agent's regret is measured, not sampled.

Two return conventions, because a greedy policy can loop for ever in cells it never learned:
``discounted`` is E[Σ γᵗ r] with the study's γ (finite for any policy, what the agents optimise);
``capped`` is the undiscounted return of an episode cut at the training step cap. Coverage
(rlinf.core.coverage) comes from the discounted occupancy.

Robust CSV, columns ``ROBUST_COLUMNS`` (a public contract), one row per (agent, seed, kind, p):

    env, agent, algo, beta, ties    world; agent name; q, sarsa or soft; β (soft only); tie rule
                                    (hard only)
    seed, kind, p                   trained seed; slip, wind or start; perturbation strength
    gamma, cap                      discount of the evaluation (the study's); the training step cap
    expected_return                 E[Σ γᵗ r] from the perturbed world's start distribution
    optimum, regret                 the perturbed world's optimal discounted return; optimum − return
    capped_return                   E[Σ_{t<cap} r], undiscounted, the episode cut at the cap
    capped_optimum, capped_regret   the same for the world's undiscounted-optimal policy; the gap
    p_cut                           probability that the agent's episode is cut at the cap
    optimum_p_cut                   the same for the discounted-optimal policy (1: at γ the optimum
                                    itself never reaches the goal, as on a strong wind)
    occupancy_entropy, visited_fraction, cliff_distance     coverage (rlinf.core.coverage)
    p_goal                          probability that the episode ends in a goal within the cap
    policy_id                       which of the agent's distinct learned policies this seed's is
                                    (0, 1, …; seeds with the same id learned the same policy)
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rlinf.core.cancel import check
from rlinf.core.chain import Chains, capped, chains, discounted, policy_iteration
from rlinf.core.coverage import coverage
from rlinf.core.exact import solve
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.perturb import KINDS, perturbed
from rlinf.core.policy import policy_without_exploration
from rlinf.core.progress import Progress, advance
from rlinf.core.training import build_mdp, train
from rlinf.study.robustness.config import (
    CHAIN_BATCH,
    MAX_PS,
    MEASURES,
    OPTIMUM_OF,
    REACHES_GOAL,
    ROBUST_COLUMNS,
    Agent,
    RobustConfig,
)


@dataclass
class RobustResult:
    """Every (agent, seed, kind, p) measurement, as arrays indexed [agent, seed, kind, p]."""

    config: RobustConfig
    agents: list[Agent]
    measures: dict[str, np.ndarray]
    """ROBUST_COLUMNS' numeric measures, each float[n_agents, n_seeds, n_kinds, n_ps]."""
    cap: int
    policy_ids: np.ndarray | None = None
    """int[n_agents, n_seeds]: each seed's policy among its agent's distinct ones (equal ids, equal
    policies); None for a result built by hand (then every seed counts as its own policy)."""
    memo: dict = field(default_factory=dict, repr=False, compare=False)
    """Verdicts already computed from this result (rlinf.study.robustness.verdict): a result is read
    by every session that asks for the same settings, so each verdict is tested once."""

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.config.seed, self.config.seed + self.config.all_seeds))

    def table(self) -> dict[str, np.ndarray]:
        """The robust CSV's columns, one row per (agent, seed, kind, p)."""
        c = self.config
        shape = self.measures["regret"].shape
        idx = np.indices(shape).reshape(4, -1)
        agents = [self.agents[i] for i in idx[0]]
        rows = {
            "env": np.full(idx.shape[1], c.env, dtype=object),
            "agent": np.array([a.name for a in agents], dtype=object),
            "algo": np.array([a.algo for a in agents], dtype=object),
            "beta": np.array([np.nan if a.beta is None else a.beta for a in agents]),
            "ties": np.array([a.ties or "" for a in agents], dtype=object),
            "seed": np.asarray(self.seed_list)[idx[1]],
            "kind": np.asarray(c.kinds, dtype=object)[idx[2]],
            "p": np.asarray(c.ps)[idx[3]],
            "gamma": np.full(idx.shape[1], c.train.gamma),
            "cap": np.full(idx.shape[1], self.cap),
        }
        rows.update({k: v.ravel() for k, v in self.measures.items()})
        rows["policy_id"] = self.policy_of()[idx[0], idx[1]]
        return {col: rows[col] for col in ROBUST_COLUMNS}

    def policy_of(self) -> np.ndarray:
        """int[n_agents, n_seeds]: :attr:`policy_ids`, or each seed its own policy when unknown."""
        if self.policy_ids is not None:
            return self.policy_ids
        n_agents, n_seeds = self.measures[next(iter(self.measures))].shape[:2]
        return np.broadcast_to(np.arange(n_seeds), (n_agents, n_seeds))

    def distinct_policies(self, agent: str) -> int:
        """How many different policies the agent learned over all seeds: the number of independent
        units its seeds really are (20 seeds of one policy are one measurement)."""
        return int(np.unique(self.policy_of()[self.names.index(agent)]).size)

    def reaches_goal(self, agent: str) -> np.ndarray:
        """bool[n_seeds]: seeds whose policy ends in the goal with probability ≥ REACHES_GOAL on the
        unperturbed world (p = 0 of the first kind; every kind's p = 0 is that world). A result
        without ``p_goal`` (built by hand) counts every seed as reaching it."""
        if "p_goal" not in self.measures:
            return np.ones(self.policy_of().shape[1], dtype=bool)
        base = int(np.argmin(self.config.ps))
        return self.measures["p_goal"][self.names.index(agent), :, 0, base] >= REACHES_GOAL

    @property
    def names(self) -> list[str]:
        return [x.name for x in self.agents]

    def optimum_loops_from(self, kind: str) -> float | None:
        """The smallest p from which the discounted-optimal policy's episode is cut at the cap more
        often than not: the discounted convention then rewards never reaching the goal."""
        cut = self.measures["optimum_p_cut"][0, 0, self.config.kinds.index(kind), :]
        looping = [p for p, c in zip(self.config.ps, cut, strict=True) if c > 0.5]
        return looping[0] if looping else None

    def series(self, kind: str, name: str, agents: Sequence[str]) -> dict[str, np.ndarray]:
        """{agent: float[n_seeds, n_ps]} of one measure on one perturbation, for a chart."""
        return {a: self.metric(a, kind, name) for a in agents}

    def optimum_line(self, kind: str, name: str) -> np.ndarray | None:
        """float[n_ps]: the perturbed worlds' optimum a return ``name`` is bounded by (None for others)."""
        best = OPTIMUM_OF.get(name)
        return None if best is None else self.measures[best][0, 0, self.config.kinds.index(kind), :]

    def metric(self, agent: str, kind: str, name: str) -> np.ndarray:
        """float[n_seeds, n_ps]: one measure of one agent on one perturbation."""
        a = [x.name for x in self.agents].index(agent)
        return self.measures[name][a, :, self.config.kinds.index(kind), :]


def train_agents(config: RobustConfig, on_progress: Progress | None = None, cancel: np.ndarray | None = None) -> dict:
    """Each algorithm's learned Q over all seeds: {("q", None): q[seeds, S, A], ("soft", β): …};
    ``on_progress(done, total)`` after each algorithm (False: Cancelled), Cancelled once
    ``cancel[0]`` is set (rlinf.core.cancel)."""
    jobs = config.trainings
    learned = {}
    for done, (algo, beta) in enumerate(jobs):
        run = train(config.train_config(algo, beta or 1.0), chunk_episodes=config.train.episodes, cancel=cancel)
        learned[(algo, beta)] = run.state.q.copy()
        advance(on_progress, done + 1, len(jobs))
    return learned


def policies(agents: list[Agent], learned: dict) -> np.ndarray:
    """float[n_agents, n_seeds, S, A]: each agent's policy without exploration, per seed."""
    return np.stack(
        [
            policy_without_exploration(learned[(a.algo, a.beta)], soft=a.algo == "soft", ties=a.ties or "split")
            for a in agents
        ]
    )


def evaluate_all(config: RobustConfig, base: TabularMDP, pi: np.ndarray, cap: int) -> dict[str, np.ndarray]:
    """Every measure of policies ``pi`` [agents, seeds, S, A] on every perturbed world."""
    n_a, n_s = pi.shape[:2]
    shape = (n_a, n_s, len(config.kinds), len(config.ps))
    out = {name: np.zeros(shape) for name in MEASURES}
    flat = pi.reshape(n_a * n_s, *pi.shape[2:])
    gamma = config.train.gamma
    for i, kind in enumerate(config.kinds):
        for j, p in enumerate(config.ps):
            mdp = perturbed(base, kind, p)
            value, occupancy, ret, cut, goal = _batched(mdp, flat, gamma, cap)
            best, best_capped, optimum_cut = optimum(mdp, kind, p, gamma, cap)
            cells = {
                "expected_return": value,
                "optimum": np.full(value.size, best),
                "regret": best - value,
                "capped_return": ret,
                "capped_optimum": np.full(value.size, best_capped),
                "capped_regret": best_capped - ret,
                "p_cut": cut,
                "optimum_p_cut": np.full(value.size, optimum_cut),
                **coverage(mdp, occupancy),
                "p_goal": goal,
            }
            for name, v in cells.items():
                out[name][:, :, i, j] = np.asarray(v).reshape(n_a, n_s)
    return out


def _batched(mdp: TabularMDP, pi: np.ndarray, gamma: float, cap: int) -> tuple[np.ndarray, ...]:
    """Discounted value, occupancy, capped return, cut probability and goal probability of policies
    ``pi`` [B, S, A], CHAIN_BATCH at a time (a chain batch holds a few S×S matrices per policy)."""
    parts = []
    for first in range(0, len(pi), CHAIN_BATCH):
        batch = pi[first : first + CHAIN_BATCH]
        c = chains(mdp, batch)
        parts.append(
            (*discounted(c, mdp.start, gamma), *capped(c, mdp.start, cap), goal_probability(mdp, batch, c, cap))
        )
    return tuple(np.concatenate(column) for column in zip(*parts, strict=True))


def goal_probability(mdp: TabularMDP, pi: np.ndarray, c: Chains, cap: int) -> np.ndarray:
    """float[B]: probability that an episode of each policy ends in a goal within ``cap`` steps —
    the capped return of a chain whose only reward is 1 on a step that terminates in a goal."""
    goals = np.zeros(mdp.n_states, dtype=bool)
    goals[list(mdp.grid.goals if mdp.grid else ())] = True
    into_goal = mdp.terminated & goals[mdp.next_state]  # [S, A, K]
    reward = np.einsum("bsa,sak->bs", pi, mdp.prob * into_goal)
    reward[:, mdp.terminal] = 0.0
    return capped(Chains(c.step, reward), mdp.start, cap)[0]


def distinct_ids(pi: np.ndarray) -> np.ndarray:
    """int[n_agents, n_seeds]: per agent, which of its distinct policies each seed's is (policies equal
    to 1e-9 in every probability are the same policy; ids in order of first appearance)."""
    ids = np.zeros(pi.shape[:2], dtype=np.int64)
    for a in range(pi.shape[0]):
        rows = np.round(pi[a].reshape(pi.shape[1], -1), 9)
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first))
        ids[a] = order[inverse.ravel()]
    return ids


def optimum(mdp: TabularMDP, kind: str, p: float, gamma: float, cap: int) -> tuple[float, float, float]:
    """The perturbed world's optimal discounted return at γ, the capped return of its undiscounted-optimal
    policy, and the probability that the discounted-optimal policy's episode is cut at the cap
    (ties split), from its start distribution: policy iteration, exact."""
    values, looping, shortest = optimal_policies(
        mdp.env_id, "slip" if kind == "start" else kind, 0.0 if kind == "start" else p, gamma
    )
    ret, cut = capped(chains(mdp, np.stack([shortest, looping])), mdp.start, cap)
    return float(mdp.start @ values), float(ret[0]), float(cut[1])


@functools.lru_cache(maxsize=4 * len(KINDS) * MAX_PS)
def optimal_policies(env_id: str, kind: str, p: float, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V* at γ, its greedy policy, the undiscounted-optimal greedy policy) of a perturbed registered world, solved once
    per process: the optima are the same for every seed, agent and session. A moved start has
    the base world's dynamics (kind "slip" at p = 0)."""
    mdp = perturbed(compile_env(env_id), kind, p)
    # value iteration to a loose tolerance gives each exact iteration its (proper) start; at γ < 1
    # the discounted optimum may loop for ever (it does on a strong wind), so γ = 1 starts afresh
    values, best = policy_iteration(mdp, gamma, solve(mdp, "hard", gamma=gamma, tol=1e-6).pi)
    _, shortest = policy_iteration(mdp, 1.0, solve(mdp, "hard", gamma=1.0, tol=1e-6).pi)
    return values, best, shortest


def robustness(
    config: RobustConfig, on_progress: Progress | None = None, cancel: np.ndarray | None = None
) -> RobustResult:
    """Train every agent over every seed, then evaluate each exactly on every perturbed world
    (Cancelled once ``cancel[0]`` is set, rlinf.core.cancel)."""
    config.validate()
    learned = train_agents(config, on_progress, cancel)
    check(cancel)
    base = build_mdp(config.train_config("q"))
    cap = config.train_config("q").resolved_max_steps(base.max_episode_steps)
    agents = config.agents
    pi = policies(agents, learned)
    return RobustResult(config, agents, evaluate_all(config, base, pi, cap), cap, distinct_ids(pi))
