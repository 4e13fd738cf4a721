"""Which goal do hard and soft agents reach? The study's §4 "soft explores multi-goal worlds"
measured per seed on ``rlinf/MultiGoal-v0``.

Hard (Q-learning) and soft agents are pretrained with every goal paying (:mod:`rlinf.study.multigoal`),
then each seed's policy without exploration is measured two ways: sampled rollouts (the goals
CSV and the histograms) and, exactly, its probability of ending at each goal, from which come
the per-seed goal entropy and largest goal share (the per-seed CSV) and the verdict.

The result keeps only where the rollouts ended, per seed (the histograms and the summary): the
goals CSV is rebuilt when asked for by sampling the same rollouts again from their seed, so a
result of 300 seeds x 20,000 rollouts holds kilobytes, not the 12 M episodes.

Goals CSV, ``GOALS_COLUMNS``, one row per (agent, seed, rollout): ``goal`` is one of
:data:`~rlinf.study.multigoal.OUTCOMES` ("none": cut at the step cap), ``return`` undiscounted.

Per-seed CSV, ``SEED_COLUMNS``, one row per (agent, seed), exact (no sampling):

    p_north ... p_west, p_none   probability of ending at each goal, or of being cut at the cap
    goal_entropy                 entropy (nats) of the goal reached, given that one is (ln 4: even)
    largest_share                probability of the likeliest goal, given that one is reached
    top_goal                     that goal; ``tie`` when several goals share the largest share
    tied_at_start                how many first moves share the maximal Q at the start (exact ties)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlinf.core.cancel import check
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.mdp import TabularMDP
from rlinf.core.policy import entropy
from rlinf.core.progress import Progress
from rlinf.study.multigoal import (
    AGENTS,
    NONE,
    OUTCOMES,
    GoalCounts,
    MultiGoalConfig,
    Pretrained,
    count_rollouts,
    policy_outcomes,
    pretrain,
    rollouts,
)

GOALS_COLUMNS = ("agent", "seed", "rollout", "goal", "return", "length")
"""Goals CSV (a public contract): one row per (agent, seed, rollout) of the policy without exploration."""
SEED_COLUMNS = (
    "agent",
    "seed",
    *(f"p_{o}" for o in OUTCOMES),
    "goal_entropy",
    "largest_share",
    "top_goal",
    "tied_at_start",
)
"""Per-seed CSV: each seed's exact goal distribution, its entropy and largest share (module docstring)."""
COMMIT_SHARE = 0.9
"""A seed commits to a goal when at least this share of its episodes that reach a goal reach that one."""


def distinct_goals(counts: np.ndarray) -> np.ndarray:
    """int[n_seeds]: how many of the four goals at least one rollout reached."""
    return (np.asarray(counts)[:, :NONE] > 0).sum(axis=1)


def goal_shares(p: np.ndarray) -> np.ndarray:
    """float[n_seeds, 4]: counts or probabilities over :data:`OUTCOMES` as shares of the episodes
    that reached a goal (NaN rows where none did)."""
    g = np.asarray(p, dtype=np.float64)[:, :NONE]
    total = g.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, g / np.where(total > 0, total, 1.0), np.nan)


def goal_entropy(p: np.ndarray) -> np.ndarray:
    """float[n_seeds]: entropy (nats) of the goal reached, given that one is (0: one goal; ln 4: even)."""
    share = goal_shares(p)
    return np.where(np.isnan(share).any(axis=1), np.nan, entropy(np.nan_to_num(share)) + 0.0)  # + 0.0: no −0


def largest_share(p: np.ndarray) -> np.ndarray:
    """float[n_seeds]: share of the likeliest goal among the episodes that reach a goal."""
    share = goal_shares(p)
    return np.where(np.isnan(share).any(axis=1), np.nan, np.nan_to_num(share).max(axis=1))


def rollout_seed(config: MultiGoalConfig, agent: str) -> int:
    """The seed of an agent's rollouts: one random stream per (run, agent), across its seeds."""
    return config.seed * 7919 + AGENTS.index(agent)


def start_ties(mdp: TabularMDP, q_per_seed: np.ndarray) -> np.ndarray:
    """int[n_seeds]: how many actions share the maximal Q at the most likely start state. A
    greedy policy that splits ties spreads its episodes over the tied moves."""
    q = np.asarray(q_per_seed)[:, int(np.argmax(mdp.start))]
    return (q == q.max(axis=1, keepdims=True)).sum(axis=1)


@dataclass(frozen=True)
class GoalsResult:
    """Which goal each pretrained agent's policy without exploration reaches, sampled and exact."""

    pretrained: Pretrained
    sampled: dict[str, GoalCounts]
    """agent -> where its rollouts ended, per seed."""
    outcomes: dict[str, np.ndarray]
    """agent -> float[n_seeds, 5]: exact probability of ending at each of :data:`OUTCOMES`."""

    def counts(self, agent: str) -> np.ndarray:
        return self.sampled[agent].counts

    def committed(self, agent: str) -> np.ndarray:
        """bool[n_seeds]: seeds whose largest goal share is at least :data:`COMMIT_SHARE`."""
        return np.nan_to_num(largest_share(self.outcomes[agent])) >= COMMIT_SHARE

    def summary(self) -> dict[str, dict[str, float]]:
        """Per agent, over seeds: exact mean goal entropy and largest share, seeds committed to one
        goal, seeds tied at the start; sampled distinct goals, seeds using >= 2, share cut, length."""
        out = {}
        for agent in AGENTS:
            c, p = self.counts(agent), self.outcomes[agent]
            out[agent] = {
                "goal_entropy": float(np.nanmean(goal_entropy(p))) if np.isfinite(goal_entropy(p)).any() else math.nan,
                "largest_share": float(np.nanmean(largest_share(p)))
                if np.isfinite(largest_share(p)).any()
                else math.nan,
                "seeds_committed": int(self.committed(agent).sum()),
                "seeds_tied_at_start": int(
                    (start_ties(self.pretrained.mdp, self.pretrained.states[agent].q) > 1).sum()
                ),
                "distinct_goals": float(distinct_goals(c).mean()),
                "seeds_multi_goal": int((distinct_goals(c) >= 2).sum()),
                "share_none": float(c[:, NONE].sum() / c.sum()),
                "mean_length": self.sampled[agent].mean_length(),
            }
        return out

    def table(self) -> dict[str, np.ndarray]:
        """GOALS_COLUMNS rows, agent-major, then seed and rollout: each agent's rollouts sampled again
        from their seed (the draws the counts came from), written into the columns in place."""
        cfg, pre = self.pretrained.config, self.pretrained
        per_agent = cfg.seeds * cfg.n_rollouts
        n = len(AGENTS) * per_agent
        out = {
            "agent": np.repeat(np.asarray(AGENTS, dtype=object), per_agent),
            "seed": np.tile(np.repeat(np.asarray(cfg.seed_list), cfg.n_rollouts), len(AGENTS)),
            "rollout": np.tile(np.arange(cfg.n_rollouts), cfg.seeds * len(AGENTS)),
            "goal": np.empty(n, dtype=object),
            "return": np.empty(n),
            "length": np.empty(n, dtype=np.int64),
        }
        names = np.asarray(OUTCOMES, dtype=object)
        for i, agent in enumerate(AGENTS):
            r = rollouts(pre.mdp, pre.policy(agent), cfg.n_rollouts, seed=rollout_seed(cfg, agent))
            rows = slice(i * per_agent, (i + 1) * per_agent)
            out["goal"][rows] = names[r.goal.ravel()]
            out["return"][rows] = r.returns.ravel()
            out["length"][rows] = r.lengths.ravel()
        return out

    def seed_table(self) -> dict[str, np.ndarray]:
        """SEED_COLUMNS rows, agent-major then seed."""
        seeds = np.asarray(self.pretrained.config.seed_list)
        parts = []
        for agent in AGENTS:
            p = self.outcomes[agent]
            share = np.nan_to_num(goal_shares(p))
            row = {"agent": np.full(len(seeds), agent, dtype=object), "seed": seeds}
            row.update({f"p_{o}": p[:, i] for i, o in enumerate(OUTCOMES)})
            row["goal_entropy"] = goal_entropy(p)
            row["largest_share"] = largest_share(p)
            tops = np.isclose(share, share.max(axis=1, keepdims=True), rtol=1e-9, atol=0.0).sum(axis=1)
            named = np.where(tops > 1, "tie", np.asarray(GOAL_NAMES, dtype=object)[share.argmax(axis=1)])
            row["top_goal"] = np.where(p[:, :NONE].sum(axis=1) > 0, named, "none").astype(object)
            row["tied_at_start"] = start_ties(self.pretrained.mdp, self.pretrained.states[agent].q)
            parts.append(row)
        return {c: np.concatenate([p[c] for p in parts]) for c in SEED_COLUMNS}

    def tied_seeds(self) -> np.ndarray:
        """bool[n_seeds]: hard seeds whose first moves share the maximal Q exactly (:func:`start_ties` > 1)."""
        return start_ties(self.pretrained.mdp, self.pretrained.states["hard"].q) > 1

    def headline(self) -> str:
        """One plain sentence: do soft agents spread over the goals and hard ones commit to one?"""
        s, n = self.summary(), self.pretrained.config.seeds
        hard, soft = s["hard"], s["soft"]
        text = (
            f"Soft agents spread over the goals (goal entropy {soft['goal_entropy']:.2f} of at most "
            f"{math.log(4):.2f} nats, {soft['seeds_committed']}/{n} seeds commit); hard agents commit to one goal "
            f"in {hard['seeds_committed']}/{n} seeds"
        )
        tied = int(self.tied_seeds().sum())
        if tied:
            text += f", {tied} of them only because tied Q-values go to the first move (the tie rule decides)"
        return text + "."

    def verdict(self) -> str:
        """What this run measured about "hard commits to one goal, soft covers every mode" (the
        paragraphs of :meth:`verdict_lines` as one)."""
        return " ".join(self.verdict_lines())

    def verdict_lines(self) -> list[str]:
        """:meth:`verdict` as short paragraphs: the measurements, then what they say. When hard
        seeds are tied at the start, their commitment (arg max) or spread (split) is the tie rule's,
        so no verdict on commitment is given."""
        config, s = self.pretrained.config, self.summary()
        hard, soft, n = s["hard"], s["soft"], config.seeds
        text = (
            f"Hard: {hard['seeds_committed']}/{n} seeds commit to one goal (≥ {COMMIT_SHARE:.0%} of the episodes "
            f"that reach a goal), mean goal entropy {hard['goal_entropy']:.2f} nats; soft: "
            f"{soft['seeds_committed']}/{n} seeds, {soft['goal_entropy']:.2f} nats (ln 4 = {math.log(4):.2f} is an "
            f"even split)."
        )
        if config.perturb:
            text += " " + shared_perturbation(config)
        tied_mask = self.tied_seeds()
        tied = int(tied_mask.sum())
        if tied and config.hard_policy == "split":
            return [
                text,
                (
                    f"{tied}/{n} hard seeds hold exactly equal Q for several first moves, and the "
                    "tie-splitting policy spreads them evenly: their spread measures the tie rule, not a "
                    "preference the agent learned. Evaluate with arg max (Table 3.1) or perturb the goal "
                    "rewards to measure commitment."
                ),
            ]
        if tied:
            top = np.nan_to_num(goal_shares(self.outcomes["hard"][tied_mask])).argmax(axis=1)
            where = ", ".join(
                f"{int((top == g).sum())} to {name}" for g, name in enumerate(GOAL_NAMES) if (top == g).any()
            )
            untied = n - tied
            rest = (
                f" Of the {untied} hard seeds without a tie, {int(self.committed('hard')[~tied_mask].sum())} commit."
                if untied
                else ""
            )
            return [
                text,
                (
                    f"{tied}/{n} hard seeds hold exactly equal Q for several first moves; the arg max takes the first "
                    f"of them in the action order ({where}), so their commitment is the tie rule's, not a preference "
                    "the agent learned: with ties split the same Q-tables spread over the tied moves."
                ),
                (
                    "This run gives no verdict on whether hard agents commit to one goal; perturb the goal rewards "
                    f"(a world without exact ties) to measure it, or split ties to see the spread.{rest}"
                ),
            ]
        if hard["seeds_committed"] == n and soft["seeds_committed"] == 0:
            return [
                text,
                (
                    "On this run every hard seed commits to one goal and no soft seed does. The study's §4 says "
                    'inference-version RL can "explore multi-goal/multi-mode environments" (fig. 4.1); it says '
                    "nothing of hard agents committing to one goal."
                ),
            ]
        return [
            text,
            (
                f"On this run the pattern is mixed: {n - hard['seeds_committed']}/{n} hard seeds spread and "
                f"{soft['seeds_committed']}/{n} soft seeds commit."
            ),
        ]


def shared_perturbation(config: MultiGoalConfig) -> str:
    """What a perturbed run's seeds share: one world, drawn once per run, and which goal pays most
    there (seeds that go to it follow the largest reward, not a preference of their own)."""
    pays = config.goal_rewards()
    listed = ", ".join(f"{g} {r:.6g}" for g, r in zip(GOAL_NAMES, pays))
    return (
        f"All {config.seeds} seeds pretrain in one perturbed world, drawn once for the run from seed {config.seed} "
        f"(goals pay {listed}): {GOAL_NAMES[int(np.argmax(pays))]} pays most for every seed."
    )


def goals_experiment(
    config: MultiGoalConfig,
    pretrained: Pretrained | None = None,
    *,
    ray_address: str | None = None,
    on_progress: Progress | None = None,
    cancel: np.ndarray | None = None,
) -> GoalsResult:
    """Pretrain (unless given: ``pretrain(config)``; on Ray with ``ray_address``, same result; ``on_progress(done,
    total)`` per cell); roll out each agent's policy without exploration and compute, exactly,
    where it ends. Cancelled once ``cancel[0]`` is set (:mod:`rlinf.core.cancel`)."""
    pre = pretrained or pretrain(config, ray_address=ray_address, on_progress=on_progress, cancel=cancel)
    sampled, exact = {}, {}
    horizon = pre.mdp.max_episode_steps or 200
    for agent in AGENTS:
        check(cancel)
        pi = pre.policy(agent)
        sampled[agent] = count_rollouts(pre.mdp, pi, config.n_rollouts, seed=rollout_seed(config, agent), cancel=cancel)
        exact[agent] = policy_outcomes(pre.mdp, pi, horizon)[2]
    return GoalsResult(pre, sampled, exact)
