"""Are soft policies easier to fine-tune (the study's §4)? A fair test on ``rlinf/MultiGoal-v0``.

Hard and soft agents pretrained with every goal paying (:mod:`rlinf.study.multigoal`) are trained on
a variant where only one goal pays (the others still end the episode, paying 0). To compare
pretrainings and not learners, each pretraining is fine-tuned by *both* learners, as labelled
conditions ``<start>/<learner>``: Q-learning starts from Q_hard or Q_soft/β, soft Q from β·Q_hard
or Q_soft (both in the same units), beside each learner from scratch (Q = 0). Every condition
uses the same constant ε and, for a seed, the same fresh random stream.

After every episode the policy without exploration (hard learner: ``config.hard_policy``; soft:
softmax) is evaluated *exactly* (:func:`~rlinf.study.multigoal.policy_outcomes`). Q-learning runs are
also evaluated under the other tie rule (:func:`other_tie_rule`): on the symmetric world pretrained hard Q
ties exactly at the start, and which rule reads those ties can decide the comparison, so the verdict
shows both and calls a difference robust only when both rules find it. A run has *reached
and held* its task at the first episode from which its expected return stays within
(1 − threshold)·|optimum| of its own learner's optimum (the exact hard-optimal policy for Q,
the exact soft-optimal policy at β for soft Q) for ``hold`` consecutive evaluations. Runs that
never do are counted as censored, never dropped. With ``goals`` = all four, every number is
over (paying goal, seed) pairs, and hard- vs soft-pretrained is a paired sign test.

Fine-tuning CSV, ``FINETUNE_COLUMNS``, one row per (condition, seed, episode): ``return``/``length``
of the training episode (with ε-exploration); ``eval_return`` the exact expected return of the
policy without exploration after that episode; ``p_goal`` its probability of ending at the paying
goal. ``condition`` is ``<start>/<learner>``, followed by ``@<goal>`` when several goals ran.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from rlinf.core.algorithms import AgentState, ChunkResult, Hyper, train_chunk
from rlinf.core.blocks import stack_chunks
from rlinf.core.config import ConfigError
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.exact import evaluate, solve
from rlinf.core.history import History
from rlinf.core.mdp import TabularMDP
from rlinf.core.rng import seed_state
from rlinf.study.distributed import cell_seeds, ray_map, ray_session
from rlinf.study.goals import start_ties
from rlinf.study.multigoal import (
    ALGO,
    HARD_POLICIES,
    MultiGoalConfig,
    Pretrained,
    policy_of,
    policy_outcomes,
    pretrain,
    variant_mdp,
)

LEARNERS = ("q", "soft")
"""The fine-tuning learners: Q-learning and soft Q-learning."""
STARTS = ("hard-pretrained", "soft-pretrained", "scratch")
"""Where a fine-tuning run starts: a pretrained agent's Q (converted to the learner's units), or Q = 0."""
CONDITIONS = tuple(f"{start}/{learner}" for learner in LEARNERS for start in STARTS)
"""The six conditions, in the order curves and tables show them."""
FINETUNE_COLUMNS = ("condition", "seed", "episode", "return", "length", "eval_return", "p_goal")
"""Fine-tuning CSV (a public contract), described in the module docstring."""
FINETUNE_STREAM = 1_000_003
"""Fine-tuning seed ``s`` draws from stream ``seed_state(s + FINETUNE_STREAM)``: a stream fresh
from pretraining's, shared by every condition of that seed."""
SIGNIFICANCE = 0.05
"""Two-sided sign-test level below which hard- vs soft-pretrained is called a robust difference."""
MIN_PAIRS = 6
"""Fewest untied pairs with which a two-sided sign test can reach :data:`SIGNIFICANCE` (2/2⁶ < 0.05)."""


def condition_parts(condition: str) -> tuple[str, str]:
    """``"soft-pretrained/q"`` -> ("soft-pretrained", "q")."""
    start, learner = condition.split("/")
    return start, learner


def initial_q(pre: Pretrained, condition: str) -> np.ndarray:
    """float[n_seeds, S, A]: a condition's starting Q in its learner's units (soft: β-scaled)."""
    start, learner = condition_parts(condition)
    if start == "scratch":
        return np.zeros_like(pre.states["hard"].q)
    agent = start.split("-")[0]
    q = pre.states[agent].q.copy()
    if ALGO[agent] == learner:
        return q
    return q / pre.config.beta if learner == "q" else q * pre.config.beta


@dataclass(frozen=True)
class FinetuneRun:
    """Every condition fine-tuned on the variant where only ``goal`` pays."""

    goal: str
    variant: TabularMDP
    optimum: dict[str, float]
    """learner -> expected return of its exact optimal policy on the variant (soft: at β)."""
    threshold: float
    hold: int
    training: dict[str, ChunkResult]
    """condition -> the training episodes (with ε-exploration), one chunk of them all."""
    evaluation: dict[str, np.ndarray]
    """condition -> float[n_seeds, episodes + 1]: exact expected return of the policy without
    exploration before fine-tuning (column 0) and after each episode."""
    p_goal: dict[str, np.ndarray]
    """condition -> float[n_seeds, episodes + 1]: its probability of ending at the paying goal."""
    other_evaluation: dict[str, np.ndarray] = field(default_factory=dict)
    """Q-learning condition -> float[n_seeds, episodes + 1]: :attr:`evaluation` of the same runs with
    the hard policy read by the other tie rule (:func:`other_tie_rule`)."""

    def threshold_return(self, condition: str) -> float:
        """The return a condition must reach: within (1 − threshold)·|optimum| of its learner's optimum."""
        best = self.optimum[condition_parts(condition)[1]]
        return best - (1.0 - self.threshold) * abs(best)

    def episodes_to_hold(self, condition: str, other_rule: bool = False) -> np.ndarray:
        """float[n_seeds]: the fewest fine-tuning episodes after which the expected return is at the
        threshold and stays there for ``hold`` evaluations (0: from the start); NaN: censored, never.
        ``other_rule``: of the evaluation under the other tie rule (Q-learning conditions only)."""
        curves = self.other_evaluation[condition] if other_rule else self.evaluation[condition]
        ok = curves >= self.threshold_return(condition) - 1e-9
        n_eval = ok.shape[1]
        out = np.full(ok.shape[0], np.nan)
        if n_eval < self.hold:
            return out
        windows = np.lib.stride_tricks.sliding_window_view(ok, self.hold, axis=1).all(axis=2)
        held = windows.any(axis=1)
        out[held] = windows[held].argmax(axis=1)
        return out


@dataclass(frozen=True)
class FinetuneResult:
    """Fine-tuning runs on one or several paying goals, from the same pretrained agents."""

    config: MultiGoalConfig
    pretrained: Pretrained
    runs: dict[str, FinetuneRun]
    """paying goal -> its run, in :data:`GOAL_NAMES` order."""

    @property
    def episodes(self) -> int:
        return self.config.finetune_episodes

    def episodes_to_hold(self, condition: str, other_rule: bool = False) -> np.ndarray:
        """float[n_goals · n_seeds]: goal-major; NaN where censored (``other_rule``: as
        :meth:`FinetuneRun.episodes_to_hold`)."""
        return np.concatenate([run.episodes_to_hold(condition, other_rule) for run in self.runs.values()])

    def tied_at_start(self, agent: str) -> int:
        """How many of ``agent``'s pretrained seeds hold exactly equal Q for several first moves."""
        return int((start_ties(self.pretrained.mdp, self.pretrained.states[agent].q) > 1).sum())

    def evaluation(self, condition: str) -> np.ndarray:
        """float[n_goals · n_seeds, episodes + 1]: expected return before and after each episode."""
        return np.concatenate([run.evaluation[condition] for run in self.runs.values()])

    def history(self, condition: str) -> History:
        """The condition's training episodes (with ε-exploration) over every (goal, seed) as one History."""
        chunks = [run.training[condition] for run in self.runs.values()]
        chunk = ChunkResult(
            0,
            np.concatenate([c.returns for c in chunks]),
            np.concatenate([c.lengths for c in chunks]),
            np.concatenate([c.truncated for c in chunks]),
            np.concatenate([c.entropy for c in chunks]),
            chunks[0].epsilon,
        )
        history = History(chunk.returns.shape[0], self.episodes)
        history.append(chunk, self.hyper(condition), 0)
        return history

    def evaluation_history(self, condition: str) -> History:
        """The exact expected return of the condition's policy without exploration over every (goal,
        seed) as a History of ``episodes + 1`` columns, for curves: column e is the evaluation after e
        episodes of fine-tuning (0: before any). Only ``returns`` is meaningful (lengths are 0)."""
        returns = self.evaluation(condition)
        hyper = self.hyper(condition)
        n = returns.shape[1]
        return History.from_arrays(
            returns=returns,
            lengths=np.zeros(returns.shape, dtype=np.int64),
            truncated=np.zeros(returns.shape, dtype=np.bool_),
            entropy=np.zeros(returns.shape),
            epsilon=np.full(n, hyper.eps_start),
            alpha=np.full(n, hyper.alpha),
            beta=np.full(n, hyper.beta),
            world_rev=np.zeros(n, dtype=np.int64),
        )

    def hyper(self, condition: str) -> Hyper:
        """The fine-tuning parameters of a condition."""
        return finetune_hyper(self.config, condition_parts(condition)[1], next(iter(self.runs.values())).variant)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per condition, over (goal, seed) runs: how many reached and held / were censored, the
        median episodes with censored runs counted as never (inf when more than half are), and the
        mean expected return before, over and at the end of fine-tuning, and final P(paying goal)."""
        out = {}
        for cond in CONDITIONS:
            e = self.episodes_to_hold(cond)
            ev = self.evaluation(cond)
            p = np.concatenate([run.p_goal[cond] for run in self.runs.values()])
            out[cond] = {
                "runs": int(e.size),
                "held": int(np.isfinite(e).sum()),
                "censored": int(np.isnan(e).sum()),
                "median_episodes": censored_median(e),
                "initial_return": float(ev[:, 0].mean()),
                "mean_return": float(ev[:, 1:].mean()),
                "final_return": float(ev[:, -1].mean()),
                "final_p_goal": float(p[:, -1].mean()),
            }
        return out

    def median_by_goal(self) -> dict[str, dict[str, float]]:
        """condition -> paying goal -> censored median of episodes to reach and hold (inf: most never did)."""
        return {c: {g: censored_median(run.episodes_to_hold(c)) for g, run in self.runs.items()} for c in CONDITIONS}

    def paired(self, learner: str, other_rule: bool = False) -> tuple[int, int, int, float]:
        """Hard- vs soft-pretrained under one learner, paired by (goal, seed): ``(soft faster,
        hard faster, ties, two-sided sign-test p)``; a censored run counts as slower than any held one.
        ``other_rule``: with the Q-learning policy read by the other tie rule (``learner == "q"``)."""
        never = self.episodes + 1.0
        hard = np.nan_to_num(self.episodes_to_hold(f"hard-pretrained/{learner}", other_rule), nan=never)
        soft = np.nan_to_num(self.episodes_to_hold(f"soft-pretrained/{learner}", other_rule), nan=never)
        wins, losses = int((soft < hard).sum()), int((soft > hard).sum())
        return wins, losses, int((soft == hard).sum()), sign_test(wins, losses)

    def verdict(self) -> str:
        """What this run measured: per learner, whether soft pretraining fine-tunes faster (the sign
        test on episodes to reach and hold), with the medians and the mean expected return beside it.
        For Q-learning, the tie rule and the pretrained seeds tied at the start are stated and the
        same runs are compared under the other tie rule too; "robust" needs both rules to agree."""
        rule, other = self.config.hard_policy, other_tie_rule(self.config.hard_policy)
        n = self.config.seeds
        parts = []
        for learner in LEARNERS:
            wins, losses, ties, p = self.paired(learner)
            name = "Q-learning" if learner == "q" else "soft Q"
            word = _word(wins, losses, p)
            median = {
                s: _episodes(censored_median(self.episodes_to_hold(f"{s}-pretrained/{learner}")))
                for s in ("hard", "soft")
            }
            mean = {s: self.evaluation(f"{s}-pretrained/{learner}")[:, 1:].mean() for s in ("hard", "soft")}
            if learner == "q":
                how = (
                    f" (its policy acts by {RULE_NAMES[rule]}; {self.tied_at_start('hard')}/{n} hard-pretrained and "
                    f"{self.tied_at_start('soft')}/{n} soft-pretrained seeds hold exactly equal Q for several first "
                    "moves)"
                )
            else:
                how = " (softmax: no tie rule)"
            text = (
                f"fine-tuned by {name}{how}, soft-pretrained was faster in {wins}, hard-pretrained in {losses}, "
                f"tied in {ties} of {wins + losses + ties} (goal, seed) pairs (sign test p = {p:.2g}; median "
                f"episodes soft {median['soft']}, hard {median['hard']}; mean expected return while "
                f"fine-tuning soft {mean['soft']:.2f}, hard {mean['hard']:.2f})"
            )
            if learner == "q":
                w2, l2, t2, p2 = self.paired(learner, other_rule=True)
                word2 = _word(w2, l2, p2)
                text += (
                    f"; the same runs with the policy read by {RULE_NAMES[other]}: soft faster in {w2}, hard in {l2}, "
                    f"tied in {t2} (p = {p2:.2g})"
                )
                sides = f"{RULE_SHORT[rule]}: {_side(wins, losses, p)}; {RULE_SHORT[other]}: {_side(w2, l2, p2)}"
                if word == word2:
                    word = f"{word}, under both tie rules"
                elif word.startswith("a robust") or word2.startswith("a robust"):
                    word = f"no robust difference: it hangs on the tie rule ({sides})"
                else:
                    word = f"no robust difference ({sides})"
            parts.append(f"{text}: {word}")
        return "; ".join(parts) + "."

    def table(self) -> dict[str, np.ndarray]:
        """FINETUNE_COLUMNS rows, goal-major, then condition, seed, episode."""
        seeds = np.asarray(self.config.seed_list)
        parts = []
        for goal, run in self.runs.items():
            for cond in CONDITIONS:
                h, ev = run.training[cond], run.evaluation[cond]
                n_seeds, n = h.returns.shape
                label = cond if len(self.runs) == 1 else f"{cond}@{goal}"
                parts.append(
                    {
                        "condition": np.full(n_seeds * n, label, dtype=object),
                        "seed": np.repeat(seeds, n),
                        "episode": np.tile(np.arange(n), n_seeds),
                        "return": h.returns.ravel(),
                        "length": h.lengths.ravel(),
                        "eval_return": ev[:, 1:].ravel(),
                        "p_goal": run.p_goal[cond][:, 1:].ravel(),
                    }
                )
        return {c: np.concatenate([p[c] for p in parts]) for c in FINETUNE_COLUMNS}


RULE_NAMES = {"argmax": "the arg max, first index on ties (Table 3.1)", "split": "greedy with ties split evenly"}
"""How the verdict names each of :data:`~rlinf.study.multigoal.HARD_POLICIES` ..."""
RULE_SHORT = {"argmax": "arg max", "split": "ties split"}
"""... and, once named, refers to it."""


def other_tie_rule(hard_policy: str) -> str:
    """The tie rule that is not ``hard_policy``."""
    return next(r for r in HARD_POLICIES if r != hard_policy)


def _word(wins: int, losses: int, p: float) -> str:
    """The sign test's reading: too few pairs, a robust difference (which way), or none."""
    if wins + losses < MIN_PAIRS:
        return f"too few untied pairs to tell (a sign test needs at least {MIN_PAIRS})"
    if p < SIGNIFICANCE:
        faster = "soft" if wins > losses else "hard"
        return f"a robust difference: {faster}-pretrained agents reach and hold the threshold sooner"
    return "no robust difference"


def _side(wins: int, losses: int, p: float) -> str:
    """One tie rule's reading, short, for the verdict's "it hangs on the tie rule (...)"."""
    if wins + losses < MIN_PAIRS:
        return "too few untied pairs"
    if p < SIGNIFICANCE:
        return f"{'soft' if wins > losses else 'hard'}-pretrained sooner at p = {p:.2g}"
    return f"no difference at p = {p:.2g}"


def _episodes(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:g}"


def censored_median(e: np.ndarray) -> float:
    """Median of episodes-to-threshold where NaN means "never" (right-censored): inf if more than
    half never got there."""
    values = np.sort(np.nan_to_num(np.asarray(e, dtype=np.float64), nan=math.inf))
    if values.size == 0:
        return math.nan
    mid = values.size // 2
    return float(values[mid]) if values.size % 2 else float(0.5 * (values[mid - 1] + values[mid]))


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test of ``wins`` against ``losses`` (ties left out); 1 with no pairs."""
    n = wins + losses
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(wins, losses) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def finetune_hyper(config: MultiGoalConfig, learner: str, mdp: TabularMDP) -> Hyper:
    eps = config.finetune_eps
    return Hyper(learner, config.alpha, config.gamma, config.beta, eps, eps, 0.0, mdp.max_episode_steps or 200)


def pretrain_finetune(
    config: MultiGoalConfig,
    pretrained: Pretrained | None = None,
    on_progress: Callable[[float], None] | None = None,
    goals: Sequence[str] | None = None,
    ray_address: str | None = None,
) -> FinetuneResult:
    """Pretrain hard and soft agents (unless given), then fine-tune every condition on the variant
    of each paying goal in ``goals`` (default: ``config.goal`` alone; :data:`GOAL_NAMES` for all).

    ``ray_address``: pretraining and fine-tuning run as Ray tasks, one per (goal, condition, seed
    block) (:mod:`rlinf.study.distributed`); the result is the local one bit for bit."""
    config.validate()
    goals = tuple(goals or (config.goal,))
    for goal in goals:
        if goal not in GOAL_NAMES:
            raise ConfigError(f"unknown goal {goal!r}: choose one of {', '.join(GOAL_NAMES)}")
    with ray_session(ray_address) if ray_address is not None else nullcontext():  # Ray starts once
        return _pretrain_finetune(config, pretrained, on_progress, [g for g in GOAL_NAMES if g in goals], ray_address)


def _pretrain_finetune(
    config: MultiGoalConfig,
    pretrained: Pretrained | None,
    on_progress: Callable[[float], None] | None,
    order: list[str],
    ray_address: str | None,
) -> FinetuneResult:
    """pretrain_finetune's work: (goal, condition, seed block) cells, here or on Ray, then each goal's run."""
    pre = pretrained or pretrain(config, ray_address=ray_address)
    seeds = config.seed_list
    cells = [
        (config, goal, cond, block, initial_q(pre, cond)[block[0] - seeds[0] : block[-1] - seeds[0] + 1])
        for goal in order
        for cond in CONDITIONS
        for block in cell_seeds(seeds, ray_address)
    ]
    if ray_address is None:
        results = []
        for i, cell in enumerate(cells):
            step = (lambda f, i=i: on_progress((i + f) / len(cells))) if on_progress else None
            results.append(finetune_cell(cell, step))
            if on_progress is not None:
                on_progress((i + 1) / len(cells))
    else:
        done = (lambda k, total: on_progress(k / total)) if on_progress else None
        results = ray_map(finetune_cell, cells, address=ray_address, on_progress=done)
    runs = {}
    for goal in order:
        variant = variant_mdp(goal, config.size)
        optimum = {
            "q": _expected_return(variant, solve(variant, "hard", gamma=config.gamma).pi),
            "soft": _expected_return(variant, solve(variant, "soft", beta=config.beta, gamma=config.gamma).pi),
        }
        mine = {c: [r for cell, r in zip(cells, results) if cell[1:3] == (goal, c)] for c in CONDITIONS}
        training = {c: stack_chunks([r[0] for r in mine[c]]) for c in CONDITIONS}
        evaluation = {c: np.concatenate([r[1] for r in mine[c]]) for c in CONDITIONS}
        p_goal = {c: np.concatenate([r[2] for r in mine[c]]) for c in CONDITIONS}
        other = {c: np.concatenate([r[3] for r in mine[c]]) for c in CONDITIONS if condition_parts(c)[1] == "q"}
        runs[goal] = FinetuneRun(
            goal, variant, optimum, config.threshold, config.hold, training, evaluation, p_goal, other
        )
    return FinetuneResult(config, pre, runs)


def finetune_cell(
    cell: tuple[MultiGoalConfig, str, str, list[int], np.ndarray],
    on_progress: Callable[[float], None] | None = None,
) -> tuple[ChunkResult, np.ndarray, np.ndarray, np.ndarray | None]:
    """One condition fine-tuned on some seeds, ``(config, paying goal, condition, seeds, starting
    Q of those seeds)``, evaluated exactly before and after each episode: the training episodes,
    the expected returns and the probabilities of the paying goal (float[n_seeds, episodes + 1]),
    and for Q-learning the expected returns with the policy read by the other tie rule (None for
    soft Q, whose softmax has no tie rule). Training does not depend on the tie rule. Seeds train
    and are evaluated independently, so any split of the seeds gives the same rows."""
    config, goal, cond, seeds, q0 = cell
    variant = variant_mdp(goal, config.size)
    cap = variant.max_episode_steps or 200
    state = AgentState.fresh(variant, seeds)
    state.q = np.array(q0, dtype=np.float64)
    state.rng = np.stack([seed_state(s + FINETUNE_STREAM) for s in seeds])
    learner = condition_parts(cond)[1]
    hyper = finetune_hyper(config, learner, variant)
    g = GOAL_NAMES.index(goal)
    n = config.finetune_episodes
    evaluation, p_goal = np.zeros((len(seeds), n + 1)), np.zeros((len(seeds), n + 1))
    other = np.zeros((len(seeds), n + 1)) if learner == "q" else None

    def measure(e: int) -> None:
        ret, _, ends = policy_outcomes(variant, policy_of(state.q, learner == "soft", config.hard_policy), cap)
        evaluation[:, e], p_goal[:, e] = ret, ends[:, g]
        if other is not None:
            pi = policy_of(state.q, False, other_tie_rule(config.hard_policy))
            other[:, e] = policy_outcomes(variant, pi, cap)[0]

    measure(0)
    chunks = []
    for e in range(n):
        chunks.append(train_chunk(variant, state, hyper, 1))
        measure(e + 1)
        if on_progress is not None and (e + 1) % 10 == 0:
            on_progress((e + 1) / n)
    return _joined(chunks), evaluation, p_goal, other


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


def _expected_return(mdp: TabularMDP, pi: np.ndarray) -> float:
    ev = evaluate(mdp, pi)
    if ev.expected_return is None:
        ret, _, _ = policy_outcomes(mdp, pi[None], mdp.max_episode_steps or 200)
        return float(ret[0])
    return float(ev.expected_return)
