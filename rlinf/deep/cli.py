"""``rlinf deep ...``: train the deep learners, and the study's deep Fig. 4.1 and 4.2.

    rlinf deep train --algo {dqn,soft-dqn,sac,td3} --env ENV --seeds K --steps N --out CSV
    rlinf deep goals --json
    rlinf deep finetune --json

``add_parser(subparsers)`` needs no JAX (``rlinf --help`` lists the command without the extra);
``run(args)`` checks for it first and says in one line how to install it. Bad input: one line on
stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable

from rlinf.core.errors import UserError
from rlinf.deep.jaxcheck import JaxMissing, require_jax

ALGOS = ("dqn", "soft-dqn", "sac", "td3")
ENVS = ("rlinf/MultiGoalContinuous-v0", "rlinf/MultiGoalDiscrete-v0", "CliffWalking-v1")
"""The worlds ``train`` runs on: the continuous one for SAC/TD3, the other two for (soft) DQN."""
MAX_SEEDS = 256
MAX_STEPS = 5_000_000
"""Env steps per seed one call may ask for (logs are kept per step: 5M steps of 16 seeds is about 1.5 GB)."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``deep`` command and its three actions, on the main CLI's subparsers."""
    deep = subparsers.add_parser("deep", help="DQN, soft DQN, SAC and TD3 (JAX; pip install '.[deep]')")
    actions = deep.add_subparsers(dest="action", required=True, metavar="ACTION")

    train = actions.add_parser("train", help="train one deep learner over a seed block; episodes to CSV/Parquet")
    train.add_argument("--algo", choices=ALGOS, required=True)
    train.add_argument("--env", help=f"one of {', '.join(ENVS)} (default: the multi-goal world of the algo's actions)")
    train.add_argument("--features", choices=("onehot", "rowcol"), default="onehot", help="CliffWalking's features")
    train.add_argument("--max-steps", type=int, default=100, help="CliffWalking's step cap (default 100)")
    train.add_argument("--seeds", type=int, default=4, help="seeds, trained as one vmapped program (default 4)")
    train.add_argument("--first-seed", type=int, default=0)
    train.add_argument("--steps", type=int, default=16_000, help="env steps per seed (default 16000)")
    train.add_argument("--beta", type=float, help="soft DQN / SAC: β, reward scale = 1/temperature (default 0.1)")
    train.add_argument("--autotune", action="store_true", help="SAC: tune the temperature to entropy −dim(A)")
    train.add_argument("--gamma", type=float, help="discount (default 0.99)")
    train.add_argument("--out", help="episodes CSV to write (Parquet if it ends in .parquet)")
    _world_flags(train)
    train.set_defaults(deep_handler=_train)

    goals = actions.add_parser("goals", help="Fig. 4.1 deep: goals reached by soft vs hard learners, replicated")
    goals.add_argument("--pair", choices=("continuous", "discrete", "both"), default="both")
    _study_flags(goals, steps=16_000)
    goals.add_argument("--rollouts", type=int, default=64, help="evaluation episodes per seed (default 64)")
    _world_flags(goals)
    goals.set_defaults(deep_handler=_goals)

    finetune = actions.add_parser("finetune", help="Fig. 4.2 deep: soft- vs hard-pretrained vs scratch, replicated")
    finetune.add_argument("--fine-tuner", choices=("dqn", "soft-dqn", "both"), default="both")
    _study_flags(finetune, steps=16_000)
    finetune.add_argument("--finetune-steps", type=int, default=8_000, help="env steps per seed (default 8000)")
    finetune.set_defaults(deep_handler=_finetune)
    deep.set_defaults(handler=run)
    return deep


def _study_flags(p: argparse.ArgumentParser, steps: int) -> None:
    p.add_argument("--seeds", type=int, default=8, help="K, seeds per block (default 8)")
    p.add_argument("--blocks", type=int, default=2, help="disjoint seed blocks (default 2)")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=steps, help=f"env steps per seed of (pre)training (default {steps})")
    p.add_argument("--beta", type=float, default=0.1, help="β of the soft learners (default 0.1)")
    p.add_argument("--json", action="store_true", help="print the report as JSON (else a short summary)")


def _world_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--actuation-cost", type=float, default=30.0, help="multi-goal: −c·|a|² per step (default 30)")
    p.add_argument("--distance-power", type=int, choices=(1, 2), default=2, help="multi-goal: d² (2) or d (1)")


def run(args: argparse.Namespace) -> int:
    """Check the extra, then the action; bad input and a missing extra are one line on stderr, exit 2."""
    try:
        require_jax()
        _check(args)
        return args.deep_handler(args)
    except (JaxMissing, UserError, ValueError) as exc:
        print(f"rlinf deep {args.action}: error: {exc}", file=sys.stderr)
        return 2


def _check(args: argparse.Namespace) -> None:
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be in 1..{MAX_SEEDS}, got {args.seeds}")
    if not 1 <= args.steps <= MAX_STEPS:
        raise ValueError(f"--steps must be in 1..{MAX_STEPS:,}, got {args.steps}")
    if args.first_seed < 0 or args.first_seed + args.seeds * getattr(args, "blocks", 1) > 2**32 - 1:
        raise ValueError(f"--first-seed must be >= 0 and leave room for the seeds, got {args.first_seed}")
    beta = getattr(args, "beta", None)
    if beta is not None and not (math.isfinite(beta) and beta > 0):
        raise ValueError(f"--beta must be a finite number > 0, got {beta}")
    gamma = getattr(args, "gamma", None)
    if gamma is not None and not 0 <= gamma < 1:
        raise ValueError(f"--gamma must be in [0, 1), got {gamma}")
    cost = getattr(args, "actuation_cost", 0.0)
    if not (math.isfinite(cost) and cost >= 0):
        raise ValueError(f"--actuation-cost must be a finite number >= 0, got {cost}")
    if getattr(args, "blocks", 1) < 1 or getattr(args, "blocks", 1) > 8:
        raise ValueError(f"--blocks must be in 1..8, got {args.blocks}")
    if getattr(args, "rollouts", 1) < 1 or getattr(args, "rollouts", 1) > 4096:
        raise ValueError(f"--rollouts must be in 1..4096, got {args.rollouts}")
    if not 1 <= getattr(args, "finetune_steps", 1) <= MAX_STEPS:
        raise ValueError(f"--finetune-steps must be in 1..{MAX_STEPS:,}, got {args.finetune_steps}")
    if not 1 <= getattr(args, "max_steps", 1) <= 100_000:
        raise ValueError(f"--max-steps must be in 1..100,000, got {args.max_steps}")


def _bar(unit: str) -> Callable[[str, int, int], None]:
    """A tqdm bar on stderr (shown on a terminal only), one per stage name."""
    from tqdm import tqdm

    bars: dict[str, tqdm] = {}

    def update(name: str, done: int, total: int) -> None:
        bar = bars.get(name)
        if bar is None:
            bar = bars[name] = tqdm(total=total, desc=name, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty())
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return update


def _train(args: argparse.Namespace) -> int:
    from rlinf.deep import trainer

    if args.env is not None and args.env not in ENVS:
        raise ValueError(f"unknown --env {args.env!r}: give one of {', '.join(ENVS)}")
    if args.out is not None:
        from rlinf.store.files import writable_target

        writable_target(args.out)  # a path that cannot be written fails before any training
    table, summary = trainer.train(
        algo=args.algo, env=args.env, features=args.features, max_steps=args.max_steps, seeds=args.seeds,
        first_seed=args.first_seed, steps=args.steps, beta=args.beta, gamma=args.gamma, autotune=args.autotune,
        actuation_cost=args.actuation_cost, distance_power=args.distance_power, progress=_bar("it"),
    )  # fmt: skip
    if args.out is not None:
        from rlinf.deep.episodes import DEEP_EPISODE_COLUMNS
        from rlinf.store.export import write_tables

        write_tables(args.out, DEEP_EPISODE_COLUMNS, [table])
    print(json.dumps(summary))
    return 0


def _goals(args: argparse.Namespace) -> int:
    from rlinf.deep import goals

    settings = goals.Settings(
        seeds=args.seeds, blocks=args.blocks, first_seed=args.first_seed, steps=args.steps, rollouts=args.rollouts,
        beta=args.beta, actuation_cost=args.actuation_cost, distance_power=args.distance_power,
    )  # fmt: skip
    pairs = tuple(goals.PAIRS) if args.pair == "both" else (args.pair,)
    report = goals.run(settings, pairs, progress=_bar("it"))
    if args.json:
        print(json.dumps(report))
    else:
        for name, pair in report["pairs"].items():
            shown = ", ".join(f"{a}: {m['mean_goals_reached']:.2f} goals" for a, m in pair["learners"].items())
            print(f"{name}: {shown}; verdict {pair['verdict']['word']}")
        print(f"{report['seconds']} s")
    return 0


def _finetune(args: argparse.Namespace) -> int:
    from rlinf.deep import finetune

    tuners = ("dqn", "soft-dqn") if args.fine_tuner == "both" else (args.fine_tuner,)
    settings = finetune.Settings(
        seeds=args.seeds, blocks=args.blocks, first_seed=args.first_seed, pretrain_steps=args.steps,
        finetune_steps=args.finetune_steps, beta=args.beta, fine_tuners=tuners,
    )  # fmt: skip
    report = finetune.run(settings, progress=_bar("it"))
    if args.json:
        print(json.dumps(report))
    else:
        for tuner, part in report["fine_tuners"].items():
            medians = ", ".join(f"{arm} {a['median_steps']:.0f}" for arm, a in part["arms"].items())
            print(f"fine-tuned by {tuner}: median steps {medians}; verdict {part['verdict']['word']}")
        print(f"{report['seconds']} s")
    return 0
