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
never do are counted as censored, never dropped. The verdict (:mod:`rlinf.study.finetune_verdict`)
tests pretrained agents, not (goal, seed) pairs, in ``replicates`` disjoint seed blocks.

Fine-tuning CSV, ``FINETUNE_COLUMNS``, one row per (condition, seed, episode): ``return``/``length``
of the training episode (with ε-exploration); ``eval_return`` the exact expected return of the
policy without exploration after that episode; ``p_goal`` its probability of ending at the paying
goal. ``condition`` is ``<start>/<learner>``, followed by ``@<goal>`` when several goals ran.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field, replace

import numpy as np

from rlinf.core.algorithms import ChunkResult, Hyper
from rlinf.core.blocks import stack_chunks
from rlinf.core.config import ConfigError
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.exact import evaluate, solve
from rlinf.core.history import History
from rlinf.core.mdp import TabularMDP
from rlinf.core.progress import Progress
from rlinf.study.distributed import cell_seeds, ray_map, ray_session
from rlinf.study.finetune_lanes import FINETUNE_STREAM, Lanes, finetune_hyper, other_tie_rule, run_lanes
from rlinf.study.finetune_verdict import (
    ARMS,
    ArmRuns,
    LearnerVerdict,
    censored_median,
    learner_verdict,
    sentence,
    sentence_lines,
)
from rlinf.study.goals import start_ties
from rlinf.study.multigoal import ALGO, MultiGoalConfig, Pretrained, policy_outcomes, pretrain, variant_mdp
from rlinf.study.replication import seed_blocks

LEARNERS = ("q", "soft")
"""The fine-tuning learners: Q-learning and soft Q-learning."""
STARTS = ("hard-pretrained", "soft-pretrained", "scratch")
"""Where a fine-tuning run starts: a pretrained agent's Q (converted to the learner's units), or Q = 0."""
CONDITIONS = tuple(f"{start}/{learner}" for learner in LEARNERS for start in STARTS)
"""The six conditions, in the order curves and tables show them."""
FINETUNE_COLUMNS = ("condition", "seed", "episode", "return", "length", "eval_return", "p_goal")
"""Fine-tuning CSV (a public contract), described in the module docstring."""
MAX_REPLICATES = 8
"""Most seed blocks one call may ask for (each block pretrains and fine-tunes its own seeds)."""
__all__ = ["FINETUNE_STREAM", "censored_median", "other_tie_rule"]  # re-exported: where callers have always found them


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
    """Every seed of every block (``seeds`` = block size × ``replicates``)."""
    pretrained: Pretrained
    runs: dict[str, FinetuneRun]
    """paying goal -> its run, in :data:`GOAL_NAMES` order."""
    replicates: int = 1
    """Disjoint seed blocks the verdict is tested in (:func:`rlinf.study.replication.seed_blocks`)."""

    @property
    def blocks(self) -> list[range]:
        return seed_blocks(self.config.seed, self.config.seeds // self.replicates, self.replicates)

    @property
    def episodes(self) -> int:
        return self.config.finetune_episodes

    @property
    def band_over(self) -> str:
        """What a curve's band is over: every (goal, seed) run, which are not independent."""
        goals = f" × {len(self.runs)} goals" if len(self.runs) > 1 else ""
        return f"{self.config.seeds} seeds{goals}"

    def verdict_rows(self) -> dict[str, list]:
        """The verdict as a table, one row per (learner, seed block), with the combined word and the
        estimate beside each, and the arms' medians (for the page and the CLI)."""
        rows: dict[str, list] = {k: [] for k in ("learner", "seeds", "soft faster", "hard faster", "tied", "p")}
        rows.update({"p (Holm)": [], "power": []})
        rows.update({k: [] for k in ("block says", "verdict", "estimate [95% interval]", *ARMS)})
        for learner, v in self.verdicts().items():
            for b in v.verdict.blocks:
                for key, value in zip(rows, (learner, f"{b.seeds[0]}–{b.seeds[-1]}", b.wins, b.losses, b.ties)):
                    rows[key].append(value)
                rows["p"].append(round(b.p, 4))
                rows["p (Holm)"].append(None if b.p_adjusted is None else round(b.p_adjusted, 4))
                rows["power"].append(f"{b.power:.0%}")
                rows["block says"].append(b.word)
                rows["verdict"].append(v.word)
                e = v.verdict
                rows["estimate [95% interval]"].append(
                    f"{_episodes(e.estimate)} [{_episodes(e.low)}, {_episodes(e.high)}]"
                )
                for arm in ARMS:
                    rows[arm].append(_episodes(v.medians[arm]))
        return rows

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
        variant = next(iter(self.runs.values())).variant
        return finetune_hyper(self.config, condition_parts(condition)[1], variant.max_episode_steps or 200)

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

    def arm_runs(self, learner: str, other_rule: bool = False) -> ArmRuns:
        """The learner's episodes to reach and hold per start, float[goals, seeds], and for
        Q-learning which seeds' starts tie exactly (scratch's Q = 0 always does)."""
        episodes = {
            start: np.stack([run.episodes_to_hold(f"{start}/{learner}", other_rule) for run in self.runs.values()])
            for start in ("scratch", "hard-pretrained", "soft-pretrained")
        }
        tied = {}
        if learner == "q":
            tied = {f"{a}-pretrained": start_ties(self.pretrained.mdp, self.pretrained.states[a].q) > 1 for a in ALGO}
            tied["scratch"] = np.ones(self.config.seeds, dtype=bool)
        return ArmRuns(episodes, tied, self.episodes + 1.0)

    def verdicts(self) -> dict[str, LearnerVerdict]:
        """Per learner: hard- vs soft-pretrained tested by agent in every seed block, against scratch."""
        return {
            learner: learner_verdict(
                learner,
                self.arm_runs(learner),
                self.blocks,
                self.arm_runs(learner, other_rule=True) if learner == "q" else None,
            )
            for learner in LEARNERS
        }

    def as_json(self) -> dict:
        """``finetune --json``: ``{"learners": {"q": ..., "soft": ...}, "headline": ..., "thresholds":
        {"0.7": ..., "0.8": ..., "0.9": ...}}`` (rlinf.study.finetune_words)."""
        from rlinf.study.finetune_words import headline, thresholds_json

        return {
            "learners": {learner: v.as_dict() for learner, v in self.verdicts().items()},
            "headline": headline(self),
            "thresholds": thresholds_json(self),
        }

    def verdict(self) -> str:
        """What this run measured, per learner, in words (:func:`rlinf.study.finetune_verdict.sentence`),
        with the pretrained seeds tied at the start stated for Q-learning."""
        rule, other = self.config.hard_policy, other_tie_rule(self.config.hard_policy)
        n = self.config.seeds
        ties = (
            f"{self.tied_at_start('hard')}/{n} hard-pretrained and {self.tied_at_start('soft')}/{n} soft-pretrained "
            "seeds hold exactly equal Q for several first moves"
        )
        parts = [
            sentence(
                v,
                "fine-tuned by Q-learning" if lr == "q" else "fine-tuned by soft Q",
                RULE_NAMES[rule] if lr == "q" else None,
                RULE_NAMES[other],
                _episodes,
            )
            for lr, v in self.verdicts().items()
        ]
        return f"{parts[0][:-1]} ({ties}). {parts[1]}"

    def verdict_lines(self) -> list[str]:
        """:meth:`verdict`'s numbers as short lines, learner by learner (the page's method section)."""
        rule = self.config.hard_policy
        lines = []
        for lr, v in self.verdicts().items():
            name = "Fine-tuned by Q-learning" if lr == "q" else "Fine-tuned by soft Q"
            lines += sentence_lines(v, name, RULE_NAMES[rule] if lr == "q" else None, _episodes)
        return lines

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


def _episodes(x: float) -> str:
    return "never" if math.isinf(x) else "n/a" if math.isnan(x) else f"{x:g}"


def pretrain_finetune(
    config: MultiGoalConfig,
    pretrained: Pretrained | None = None,
    on_progress: Progress | None = None,
    goals: Sequence[str] | None = None,
    ray_address: str | None = None,
    replicates: int = 1,
    cancel: np.ndarray | None = None,
) -> FinetuneResult:
    """Pretrain hard and soft agents (unless given), then fine-tune every condition on the variant
    of each paying goal in ``goals`` (default: ``config.goal`` alone; :data:`GOAL_NAMES` for all).

    ``replicates``: ``config.seeds`` is one block; R disjoint blocks S…S+K−1, S+K…S+2K−1, … are
    pretrained and fine-tuned (a given ``pretrained`` must hold all K·R seeds), and the verdict is
    tested block by block. ``ray_address``: pretraining and fine-tuning run as Ray tasks, one per
    (goal, condition, seed block) (:mod:`rlinf.study.distributed`); the result is the local one bit
    for bit. ``cancel`` (local training only): Cancelled once ``cancel[0]`` is set (:mod:`rlinf.core.cancel`)."""
    if not isinstance(replicates, int) or not 1 <= replicates <= MAX_REPLICATES:
        raise ConfigError(f"replicates must be in 1..{MAX_REPLICATES}, got {replicates}")
    config = replace(config, seeds=config.seeds * replicates).validate()
    goals = tuple(goals or (config.goal,))
    for goal in goals:
        if goal not in GOAL_NAMES:
            raise ConfigError(f"unknown goal {goal!r}: choose one of {', '.join(GOAL_NAMES)}")
    if pretrained is not None and pretrained.config.seed_list != config.seed_list:
        raise ConfigError(f"the pretrained agents hold seeds {pretrained.config.seed_list}, not {config.seed_list}")
    order = [g for g in GOAL_NAMES if g in goals]
    with ray_session(ray_address) if ray_address is not None else nullcontext():  # Ray starts once
        return replace(
            _pretrain_finetune(config, pretrained, on_progress, order, ray_address, cancel), replicates=replicates
        )


def _pretrain_finetune(
    config: MultiGoalConfig,
    pretrained: Pretrained | None,
    on_progress: Progress | None,
    order: list[str],
    ray_address: str | None,
    cancel: np.ndarray | None = None,
) -> FinetuneResult:
    """pretrain_finetune's work: (goal, condition, seed block) cells, all at once here
    (:func:`rlinf.study.finetune_lanes.run_lanes`) or one Ray task each, then each goal's run."""
    pre = pretrained or pretrain(config, ray_address=ray_address, cancel=cancel)
    seeds = config.seed_list
    cells = [
        (config, goal, cond, block, initial_q(pre, cond)[block[0] - seeds[0] : block[-1] - seeds[0] + 1])
        for learner in LEARNERS
        for goal in order
        for cond in CONDITIONS
        if condition_parts(cond)[1] == learner
        for block in cell_seeds(seeds, ray_address)
    ]
    if ray_address is None:
        results = run_lanes(config, [_lanes(cell) for cell in cells], on_progress, cancel)
    else:
        results = ray_map(finetune_cell, cells, address=ray_address, on_progress=on_progress)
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


def _lanes(cell: tuple[MultiGoalConfig, str, str, list[int], np.ndarray]) -> Lanes:
    _, goal, cond, seeds, q0 = cell
    return Lanes(goal, condition_parts(cond)[1], list(seeds), q0)


def finetune_cell(
    cell: tuple[MultiGoalConfig, str, str, list[int], np.ndarray],
) -> tuple[ChunkResult, np.ndarray, np.ndarray, np.ndarray | None]:
    """One condition fine-tuned on some seeds, ``(config, paying goal, condition, seeds, starting
    Q of those seeds)``, evaluated exactly before and after each episode (a Ray task): the
    :data:`rlinf.study.finetune_lanes.Outcome` of those lanes. Seeds train and are evaluated
    independently, so any split of the seeds gives the same rows."""
    return run_lanes(cell[0], [_lanes(cell)])[0]


def _expected_return(mdp: TabularMDP, pi: np.ndarray) -> float:
    ev = evaluate(mdp, pi)
    if ev.expected_return is None:
        ret, _, _ = policy_outcomes(mdp, pi[None], mdp.max_episode_steps or 200)
        return float(ret[0])
    return float(ev.expected_return)
