"""``python -m bench``: agent-steps/s of every kernel beside the study's own loop (and, with
``--targets``, the speed targets beside their reference figures). Run from a checkout: the
benchmarks are not part of the installed package."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from rlinf.cli import main as rlinf_main
from rlinf.cli.common import USAGE_ERRORS, add_ray_flag
from rlinf.cli.main import _Parser
from rlinf.core.config import ConfigError, TrainConfig


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m bench", description="agent-steps/s of every kernel beside the study's own loop")
    p.add_argument("--episodes", type=int, default=1000, help="episodes per seed (default 1000)")
    p.add_argument("--seeds", type=int, default=128, help="seeds trained per measurement (default 128)")
    p.add_argument("--budget", type=float, default=3.0, help="seconds for each study loop (default 3)")
    add_ray_flag(
        p,
        "also time the default sweep locally and on Ray (a local Ray without ADDRESS)",
    )
    p.add_argument(
        "--targets",
        action="store_true",
        help="only the speed targets (kernels vs a plain C loop, train --out on 1 and every core, "
        "the study pages' defaults, a cold start), each beside its reference figure",
    )
    p.add_argument("--finetune", action="store_true", help="with --targets: only the fine-tuning page's row")
    p.add_argument(
        "--deep",
        action="store_true",
        help="only rlinf's SAC beside sbx's on one core, and the JAX env's steps/s (bench/deep_sbx.py; builds its "
        "own venv with sbx-rl once)",
    )
    return p


def run(args: argparse.Namespace) -> int:
    if args.deep:
        from bench.deep_sbx import main as deep_main

        return deep_main([])
    from bench.kernels import main as bench_main

    TrainConfig(episodes=args.episodes, seeds=args.seeds).validate()  # the ranges training has, before any timing
    if not (math.isfinite(args.budget) and args.budget > 0):
        raise ConfigError(f"budget must be a number of seconds > 0, got {args.budget:g}")
    if args.ray:  # before the local part's minutes, not after them
        from rlinf.study.distributed import require_ray

        require_ray()
    if args.targets:
        from bench.targets import finetune_row
        from bench.targets import main as targets_main

        if args.finetune:
            finetune_row(rlinf_main)
        else:
            targets_main(rlinf_main, episodes=args.episodes, seeds=args.seeds)
        return 0
    bench_main(rlinf_main, episodes=args.episodes, seeds=args.seeds, budget_s=args.budget, ray_address=args.ray)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return run(args)
    except USAGE_ERRORS as exc:
        print(f"python -m bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
