"""Fine-tuning's inner loop, every (goal, condition, seed) at once: one episode of training, then
an exact evaluation of the policy without exploration, repeated.

Every fine-tuning run is one *lane*. Per learner, all lanes of a paying goal train in one kernel
call per episode, and all lanes of the learner, whatever their goal, are evaluated in one
vectorised forward pass (:func:`rlinf.study.multigoal.policy_outcomes` with a reward table per
lane: the variants differ only in which goal pays). The two learners run on two threads (the
kernels release the GIL). A lane's numbers do not depend on which lanes run beside it, so a Ray
cell of one (goal, condition, seed block) gives the same bits as the whole batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.core.cancel import finished
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.mdp import TabularMDP
from rlinf.core.progress import Progress, advance
from rlinf.core.rng import seed_state
from rlinf.study.greedy_policies import greedy_policies
from rlinf.study.multigoal import HARD_POLICIES, MultiGoalConfig, policy_of, policy_outcomes, variant_mdp

FINETUNE_STREAM = 1_000_003
"""Fine-tuning seed ``s`` draws from stream ``seed_state(s + FINETUNE_STREAM)``: a stream fresh
from pretraining's, shared by every condition of that seed."""


_HALVES = ThreadPoolExecutor(max_workers=2, thread_name_prefix="rlinf-forward")
"""Evaluates the second half of a wide batch of lanes while the caller does the first."""


@dataclass(frozen=True)
class Lanes:
    """Some seeds of one condition on one paying goal, with their starting Q (learner's units)."""

    goal: str
    learner: str
    seeds: list[int]
    q0: np.ndarray


Outcome = tuple[ChunkResult, np.ndarray, np.ndarray, "np.ndarray | None"]
"""Per lane group: the training episodes, the exact expected return and P(paying goal) before and
after each episode (float[n_seeds, episodes + 1]), and for Q-learning the expected return with the
policy read by the other tie rule (None for soft Q)."""


def other_tie_rule(hard_policy: str) -> str:
    """The tie rule that is not ``hard_policy``."""
    return next(r for r in HARD_POLICIES if r != hard_policy)


def finetune_hyper(config: MultiGoalConfig, learner: str, max_steps: int) -> Hyper:
    """Fine-tuning's parameters: the pretraining step size and discount, a constant ε."""
    eps = config.finetune_eps
    return Hyper(learner, config.alpha, config.gamma, config.beta, eps, eps, 0.0, max_steps)


def run_lanes(
    config: MultiGoalConfig,
    groups: Sequence[Lanes],
    on_progress: Progress | None = None,
    cancel: np.ndarray | None = None,
) -> list[Outcome]:
    """Fine-tune every group for ``config.finetune_episodes``; one outcome per group, in order.

    The groups are split into units (each learner's groups in two halves of about equal lanes:
    :func:`work_units`) that run on two threads, the costliest first; a lane's numbers do not
    depend on the lanes beside it, so any split gives the same bits. ``on_progress(done, total)``
    counts episodes over all units, on the calling thread only, and stops the units if it says
    False (Cancelled); Cancelled too once ``cancel[0]`` is set (:mod:`rlinf.core.cancel`)."""
    units = work_units(groups)
    flag = np.zeros(1, dtype=np.uint8) if cancel is None else cancel
    episodes = [0] * len(units)  # each unit writes its own count
    total = config.finetune_episodes * len(units)
    out: list[Outcome | None] = [None] * len(groups)
    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="rlinf-finetune") as pool:
        futures = [
            pool.submit(_learner_pass, config, [groups[i] for i in idx], episodes, k, flag, len(units) == 1)
            for k, idx in enumerate(units)
        ]
        try:
            pending = set(futures)
            while pending:
                _, pending = wait(pending, timeout=0.1, return_when=FIRST_EXCEPTION)
                if any(f.exception() is not None for f in futures if f.done()):
                    break
                advance(on_progress, sum(episodes), total)
        finally:
            flag[0] = flag[0] or any(not f.done() for f in futures)  # a unit failed or the callback stopped
        for idx, f in zip(units, futures):
            for i, r in zip(idx, f.result()):
                out[i] = r
    return out  # type: ignore[return-value]


def work_units(groups: Sequence[Lanes]) -> list[list[int]]:
    """Group indices in units that can run side by side: per learner, its groups (which come goal
    by goal) cut in two runs of about equal lanes; soft Q's units first, since every episode's
    softmax policy is new and evaluated again (a greedy one rarely changes)."""
    by_learner: dict[str, list[int]] = {}
    for i, g in enumerate(groups):
        by_learner.setdefault(g.learner, []).append(i)
    units = []
    for learner in sorted(by_learner, key=lambda name: name != "soft"):
        idx = by_learner[learner]
        sizes = np.cumsum([len(groups[i].seeds) for i in idx])
        cut = int(np.searchsorted(sizes, sizes[-1] / 2)) + 1 if len(idx) > 1 else len(idx)
        units += [part for part in (idx[:cut], idx[cut:]) if part]
    return units


def _learner_pass(
    config: MultiGoalConfig,
    groups: list[Lanes],
    episodes: list[int],
    unit: int,
    cancel: np.ndarray,
    split: bool,
) -> list[Outcome]:
    """One learner's groups, side by side: train each goal's lanes, then evaluate all lanes;
    ``episodes[unit]`` counts the episodes done. ``split``: a wide evaluation runs in two halves
    on two cores (when this is the only unit)."""
    learner = groups[0].learner
    variants = {g: variant_mdp(g, config.size) for g in dict.fromkeys(x.goal for x in groups)}
    mdp = next(iter(variants.values()))
    cap = mdp.max_episode_steps or 200
    hyper = finetune_hyper(config, learner, cap)
    sizes = [len(x.seeds) for x in groups]
    edges = np.concatenate([[0], np.cumsum(sizes)])
    q = np.concatenate([np.asarray(x.q0, dtype=np.float64) for x in groups])
    rng = np.stack([seed_state(s + FINETUNE_STREAM) for x in groups for s in x.seeds])
    visits = np.zeros(q.shape[:2], dtype=np.int64)
    lanes = [slice(edges[i], edges[i + 1]) for i in range(len(groups))]
    by_goal = {g: [i for i, x in enumerate(groups) if x.goal == g] for g in variants}
    spans = {g: slice(edges[ix[0]], edges[ix[-1] + 1]) for g, ix in by_goal.items()}
    if any(ix != list(range(ix[0], ix[-1] + 1)) for ix in by_goal.values()):
        raise ValueError("lane groups must come goal by goal")
    states = {g: AgentState(q[sp], rng[sp], visits[sp]) for g, sp in spans.items()}
    rewards = np.ascontiguousarray(  # float[S, A, K, lanes]: what each lane's variant pays
        np.concatenate([np.repeat(variants[x.goal].reward[..., None], len(x.seeds), axis=-1) for x in groups], axis=-1),
        dtype=np.float64,
    )
    goal_ix = np.concatenate([np.full(len(x.seeds), GOAL_NAMES.index(x.goal)) for x in groups])
    n = config.finetune_episodes
    evaluation, p_goal = np.zeros((q.shape[0], n + 1)), np.zeros((q.shape[0], n + 1))
    other = np.zeros((q.shape[0], n + 1)) if learner == "q" else None
    rows = np.arange(q.shape[0])
    rules = [None] if learner == "soft" else [config.hard_policy, other_tie_rule(config.hard_policy)]
    memo = [_Remembered(mdp, cap, rewards, cancel, split) for _ in rules]

    def measure(e: int) -> None:
        for rule, pi, seen in zip(rules, _readings(q, rules), memo):
            ret, ends = seen.outcomes(pi)
            if rule == rules[-1] and other is not None:
                other[:, e] = ret
            else:
                evaluation[:, e], p_goal[:, e] = ret, ends[rows, goal_ix]

    measure(0)
    chunks: dict[str, list[ChunkResult]] = {g: [] for g in variants}
    for e in range(n):
        for g, state in states.items():
            chunks[g].append(finished(train_chunk(variants[g], state, hyper, 1, cancel, threads=False)))
        measure(e + 1)
        episodes[unit] = e + 1
    joined = {g: _joined(c) for g, c in chunks.items()}
    outcomes = []
    for i, x in enumerate(groups):
        base = spans[x.goal].start
        mine = slice(lanes[i].start - base, lanes[i].stop - base)
        c = joined[x.goal]
        chunk = ChunkResult(0, c.returns[mine], c.lengths[mine], c.truncated[mine], c.entropy[mine], c.epsilon)
        ev, pg = evaluation[lanes[i]], p_goal[lanes[i]]
        outcomes.append((chunk, ev, pg, None if other is None else other[lanes[i]]))
    return outcomes


def _readings(q: np.ndarray, rules: list[str | None]) -> list[np.ndarray]:
    """The lanes' policies without exploration, one per rule (None: softmax)."""
    if rules == [None]:
        return [policy_of(q, True)]
    first, split = greedy_policies(q)
    return [{"argmax": first, "split": split}[rule] for rule in rules]


class _Remembered:
    """Exact outcomes of the lanes' policies, re-evaluating only lanes whose policy changed since
    the last call: a greedy policy rarely changes between episodes (a softmax one always does)."""

    def __init__(self, mdp: TabularMDP, cap: int, rewards: np.ndarray, cancel: np.ndarray, split: bool) -> None:
        self.mdp, self.cap, self.rewards, self.cancel, self.split = mdp, cap, rewards, cancel, split
        self.pi: np.ndarray | None = None
        self.ret = self.ends = np.zeros(0)

    def outcomes(self, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """float[lanes] expected returns and float[lanes, outcomes] end probabilities of ``pi``."""
        changed = np.ones(pi.shape[0], dtype=bool) if self.pi is None else (pi != self.pi).any(axis=(1, 2))
        if self.pi is None:
            self.ret, self.ends = self._evaluated(pi, self.rewards)
        elif changed.any():
            ret, ends = self._evaluated(pi[changed], self.rewards[..., changed])
            self.ret, self.ends = self.ret.copy(), self.ends.copy()
            self.ret[changed], self.ends[changed] = ret, ends
        self.pi = pi
        return self.ret, self.ends

    def _evaluated(self, pi: np.ndarray, rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """policy_outcomes of the lanes; many lanes in two halves on two cores if ``split`` (lanes
        are independent)."""
        if pi.shape[0] < 64 or not self.split:
            ret, _, ends = policy_outcomes(self.mdp, pi, self.cap, rewards, self.cancel)
            return ret, ends
        half = pi.shape[0] // 2
        later = _HALVES.submit(policy_outcomes, self.mdp, pi[half:], self.cap, rewards[..., half:], self.cancel)
        try:
            ret, _, ends = policy_outcomes(self.mdp, pi[:half], self.cap, rewards[..., :half], self.cancel)
        finally:
            ret2, _, ends2 = later.result()
        return np.concatenate([ret, ret2]), np.concatenate([ends, ends2])


def _joined(chunks: list[ChunkResult]) -> ChunkResult:
    """Consecutive one-episode chunks as one chunk."""
    cat = lambda name: np.concatenate([getattr(c, name) for c in chunks], axis=1)
    return ChunkResult(
        chunks[0].episode0,
        cat("returns"),
        cat("lengths"),
        cat("truncated"),
        cat("entropy"),
        np.concatenate([c.epsilon for c in chunks]),
    )
