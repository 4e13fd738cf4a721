"""``rlinf goals`` and ``rlinf finetune``: the study's Fig. 4.1 and 4.2 stand-ins on the grid."""

from __future__ import annotations

import argparse
import json

from rlinf.cli.common import add_ray_flag, progress_bar, write_table
from rlinf.cli.flags import add_field_flags
from rlinf.core.config import RANGES, ConfigError
from rlinf.store.export import (
    writable_target,
)


def add_multigoal(sub) -> None:
    from rlinf.core.envs import GOAL_NAMES
    from rlinf.study.finetune import FINETUNE_COLUMNS
    from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS
    from rlinf.study.multigoal import HARD_POLICIES, SIZE_RANGE, MultiGoalConfig

    common = argparse.ArgumentParser(add_help=False)
    add_field_flags(
        common,
        MultiGoalConfig,
        {
            "seeds": "seeds",
            "seed": "seed",
            "beta": "beta",
            "size": "size",
            "hard-policy": "hard_policy",
            "perturb": "perturb",
        },
        ranges={"seed": f"in {RANGES['seed']}", "size": SIZE_RANGE},
        choices={"hard_policy": HARD_POLICIES},
        metavars={"perturb": "EPS"},
    )
    common.add_argument("--out", required=True, help="CSV to write (Parquet if it ends in .parquet)")
    add_ray_flag(
        common,
        "train (agent or condition, seed block) cells as Ray tasks: on the cluster at ADDRESS "
        "(auto: the running one), or on a Ray started for the call when no ADDRESS is "
        "given; same CSV. Needs rlinf[ray]",
    )
    p = sub.add_parser(
        "goals",
        parents=[common],
        help="which MultiGoal goal each rollout of hard and soft agents reaches",
        description="Train Q-learning and soft Q on rlinf/MultiGoal-v0 (all four goals pay), then roll "
        "out each seed's policy without exploration. CSV columns: " + ",".join(GOALS_COLUMNS) + ". "
        "--seeds-out: one row per (agent, seed), exact: " + ",".join(SEED_COLUMNS) + ".",
    )
    add_field_flags(p, MultiGoalConfig, {"episodes": "pretrain_episodes", "rollouts": "n_rollouts"})
    p.add_argument(
        "--seeds-out", help="also write each seed's exact goal distribution, goal entropy and largest share here"
    )
    p.set_defaults(handler=_goals)
    p = sub.add_parser(
        "finetune",
        parents=[common],
        help="pretrain on MultiGoal, fine-tune where one goal pays, vs scratch",
        description="Pretrain hard and soft agents on rlinf/MultiGoal-v0, fine-tune each pretraining with both "
        "learners (conditions <start>/<learner>) on a variant where only --goal pays, beside both learners "
        "from scratch. CSV columns: "
        + ",".join(FINETUNE_COLUMNS)
        + " (return/length: the training episode; eval_return: exact expected return of the policy "
        "without exploration after it; p_goal: its probability of ending at the paying goal; with --goal all "
        "the condition reads <start>/<learner>@<goal>).",
    )
    add_field_flags(
        p,
        MultiGoalConfig,
        {
            "goal": "goal",
            "pretrain": "pretrain_episodes",
            "episodes": "finetune_episodes",
            "finetune-eps": "finetune_eps",
            "threshold": "threshold",
            "hold": "hold",
        },
        choices={"goal": (*GOAL_NAMES, "all")},
        notes={"goal": "or all: each of the four in turn"},
    )
    p.add_argument(
        "--replicates",
        type=int,
        default=2,
        metavar="R",
        help="disjoint seed blocks S..S+K-1, S+K..S+2K-1, ... the verdict is tested in; robust only if every "
        "block agrees (default 2). Power: the default K = 8 has 3%% power to see an 80/20 split in both blocks "
        "(words say not-detected); --seeds 36 --replicates 2 reaches 83%% after Holm over 4 tests "
        "(62 s with --goal all at --size 9 on a shared 2-core machine)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help='print only the verdict as JSON: {"learners": {"q": ..., "soft": ...}} (see README)',
    )
    p.set_defaults(handler=_finetune)


def _multigoal_config(args: argparse.Namespace, **fixed):
    """The validated MultiGoalConfig of the flags (every field a flag sets), with ``fixed`` fields
    set; MultiGoalConfig.validate bounds seeds, rollouts and seeds x rollouts before anything is
    allocated."""
    from dataclasses import fields

    from rlinf.study.multigoal import MultiGoalConfig

    given = {f.name: getattr(args, f.name) for f in fields(MultiGoalConfig) if hasattr(args, f.name)}
    return MultiGoalConfig(**{**given, **fixed}).validate()


def _goals(args: argparse.Namespace) -> int:
    from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS, goals_experiment

    config = _multigoal_config(args)
    writable_target(args.out)
    if args.seeds_out:
        writable_target(args.seeds_out)
    result = goals_experiment(config, ray_address=args.ray, on_progress=progress_bar("cell"))
    write_table(args.out, GOALS_COLUMNS, result.table())
    if args.seeds_out:
        write_table(args.seeds_out, SEED_COLUMNS, result.seed_table())
    for agent, row in result.summary().items():
        print(
            f"{agent}: goal entropy {row['goal_entropy']:.3f} nats, largest goal share {row['largest_share']:.3f} "
            f"(means over seeds, exact); {row['seeds_committed']}/{config.seeds} seeds committed to one goal; "
            f"{row['seeds_tied_at_start']}/{config.seeds} tied at the start"
        )
    print(result.verdict())
    print(f"wrote {args.out}" + (f" and {args.seeds_out}" if args.seeds_out else ""))
    return 0


def _finetune(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from rlinf.core.envs import GOAL_NAMES
    from rlinf.study.finetune import FINETUNE_COLUMNS, MAX_REPLICATES, pretrain_finetune

    goals = GOAL_NAMES if args.goal == "all" else (args.goal,)
    config = _multigoal_config(args, goal=goals[0])
    if not 1 <= args.replicates <= MAX_REPLICATES:
        raise ConfigError(f"replicates must be in 1..{MAX_REPLICATES}, got {args.replicates}")
    replace(config, seeds=config.seeds * args.replicates).validate()  # every block's seeds, bounded
    writable_target(args.out)
    result = pretrain_finetune(
        config,
        goals=goals,
        ray_address=args.ray,
        on_progress=progress_bar("episode"),
        replicates=args.replicates,
    )
    write_table(args.out, FINETUNE_COLUMNS, result.table())
    if args.json:
        print(json.dumps(result.as_json()))
        return 0
    run = next(iter(result.runs.values()))
    print(
        f"paying goal(s): {', '.join(goals)}; reached = within {1 - config.threshold:g} x |optimum| of the own "
        f"learner's optimum (q {run.optimum['q']:.2f}, soft {run.optimum['soft']:.2f}) for {config.hold} "
        f"evaluations"
    )
    for cond, row in result.summary().items():
        median = "never (censored)" if row["median_episodes"] == float("inf") else f"{row['median_episodes']:.1f}"
        print(
            f"{cond}: reached and held by {row['held']}/{row['runs']} runs ({row['censored']} censored), median "
            f"{median} episodes; mean expected return over fine-tuning {row['mean_return']:.2f}, at the end "
            f"{row['final_return']:.2f}"
        )
    print(result.verdict())
    print(f"wrote {args.out}")
    return 0
