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
import sys
import typing
from collections.abc import Callable, Sequence

from rlinf.core.errors import UserError
from rlinf.core.params import params_of
from rlinf.deep.jaxcheck import JaxMissing, require_jax
from rlinf.deep.settings import FinetuneSettings, GoalsSettings, TrainSettings, flag_of, from_args, validate

RAY_HELP = (
    "train the seed blocks as Ray tasks (no ADDRESS: a Ray started for the call on this machine; "
    "auto: the running cluster)"
)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``deep`` command and its three actions, on the main CLI's subparsers."""
    deep = subparsers.add_parser("deep", help="DQN, soft DQN, SAC and TD3 (JAX; pip install '.[deep]')")
    actions = deep.add_subparsers(dest="action", required=True, metavar="ACTION")

    train = actions.add_parser("train", help="train one deep learner over a seed block; episodes to CSV/Parquet")
    add_flags(train, TrainSettings, required=("algo",))
    train.add_argument("--out", help="episodes CSV to write (Parquet if it ends in .parquet)")
    train.set_defaults(deep_handler=_train, settings=TrainSettings)

    goals = actions.add_parser("goals", help="Fig. 4.1 deep: goals reached by soft vs hard learners, replicated")
    goals.add_argument("--pair", choices=("continuous", "discrete", "both"), default="both")
    add_flags(goals, GoalsSettings)
    goals.set_defaults(deep_handler=_goals, settings=GoalsSettings)

    finetune = actions.add_parser("finetune", help="Fig. 4.2 deep: soft- vs hard-pretrained vs scratch, replicated")
    finetune.add_argument("--fine-tuner", choices=("dqn", "soft-dqn", "both"), default="both")
    add_flags(finetune, FinetuneSettings)
    finetune.set_defaults(deep_handler=_finetune, settings=FinetuneSettings)
    for p in (goals, finetune):
        p.add_argument("--json", action="store_true", help="print the report as JSON (else a short summary)")
    for p in (train, goals, finetune):
        p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS", help=RAY_HELP)
    deep.set_defaults(handler=run)
    return deep


def add_flags(parser: argparse.ArgumentParser, cls: type, required: Sequence[str] = ()) -> None:
    """``--flag`` for each field of ``cls`` with a spec: its help the spec's doc, range and
    default; its type the field's; its choices the spec's. Ranges are checked by
    :func:`rlinf.deep.settings.validate` after parsing, so the message names the flag and range."""
    base, hints = cls(), typing.get_type_hints(cls)
    for name, spec in params_of(cls).items():
        default, flag = getattr(base, name), flag_of(name, cls)
        if hints[name] is bool:
            parser.add_argument(flag, dest=name, action="store_true", help=spec.doc)
            continue
        kind = next(t for t in (bool, int, float, str) if t is hints[name] or t in typing.get_args(hints[name]))
        allowed = f"; {spec.range.text}" if spec.range is not None else ""
        said = name in required or "default" in spec.doc
        shown = "" if said else f" (default {'the learner’s' if default is None else default})"
        parser.add_argument(
            flag, dest=name, type=kind, default=None if name in required else default, required=name in required,
            choices=spec.choices or None, metavar=None if spec.choices else name.upper(),
            help=f"{spec.doc}{allowed}{shown}",
        )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Check the extra, then the flags, then the action; bad input and a missing extra are one
    line on stderr, exit 2."""
    try:
        require_jax()
        settings = validate(from_args(args.settings, args))
        if args.ray is not None:
            from rlinf.study.distributed import require_ray

            require_ray()
        return args.deep_handler(args, settings)
    except (JaxMissing, UserError, ValueError) as exc:
        print(f"rlinf deep {args.action}: error: {exc}", file=sys.stderr)
        return 2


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


def _train(args: argparse.Namespace, settings: TrainSettings) -> int:
    from rlinf.deep import trainer

    if args.out is not None:
        from rlinf.store.files import writable_target

        writable_target(args.out)  # a path that cannot be written fails before any training
    table, summary = trainer.train(**settings.__dict__, progress=_bar("it"), ray_address=args.ray)
    if args.out is not None:
        from rlinf.deep.episodes import DEEP_EPISODE_COLUMNS
        from rlinf.store.export import write_tables

        write_tables(args.out, DEEP_EPISODE_COLUMNS, [table])
    print(json.dumps(summary))
    return 0


def _goals(args: argparse.Namespace, settings: GoalsSettings) -> int:
    from rlinf.deep import goals

    pairs = tuple(goals.PAIRS) if args.pair == "both" else (args.pair,)
    report = goals.run(settings, pairs, progress=_bar("it"), ray_address=args.ray)
    if args.json:
        print(json.dumps(report))
    else:
        for name, pair in report["pairs"].items():
            shown = ", ".join(f"{a}: {m['mean_goals_reached']:.2f} goals" for a, m in pair["learners"].items())
            print(f"{name}: {shown}; verdict {pair['verdict']['word']}")
        print(f"{report['seconds']} s")
    return 0


def _finetune(args: argparse.Namespace, settings: FinetuneSettings) -> int:
    from dataclasses import replace

    from rlinf.deep import finetune

    tuners = ("dqn", "soft-dqn") if args.fine_tuner == "both" else (args.fine_tuner,)
    report = finetune.run(replace(settings, fine_tuners=tuners), progress=_bar("it"), ray_address=args.ray)
    if args.json:
        print(json.dumps(report))
    else:
        for tuner, part in report["fine_tuners"].items():
            medians = ", ".join(f"{arm} {a['median_steps']:.0f}" for arm, a in part["arms"].items())
            print(f"fine-tuned by {tuner}: median steps {medians}; verdict {part['verdict']['word']}")
        print(f"{report['seconds']} s")
    return 0
