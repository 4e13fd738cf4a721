"""``rlinf robust``: the robustness study headless — a CSV of exact measurements and a JSON verdict."""

from __future__ import annotations

import argparse
import json
import math

from rlinf.core.config import ConfigError, TrainConfig, parse_betas
from rlinf.core.perturb import KINDS
from rlinf.store.export import writable_target, write_tables
from rlinf.study.robustness import DEFAULT_BETAS, DEFAULT_PS, ROBUST_COLUMNS, RobustConfig, robustness


def add_robust(sub) -> None:
    """Register the ``robust`` subcommand on ``sub`` (argparse subparsers)."""
    p = sub.add_parser(
        "robust",
        help="Q-learning, SARSA and soft Q trained on the cliff, evaluated exactly on slip/wind/moved-start worlds",
        description="Train q, sarsa and soft Q at each beta with the study's settings on --env, then evaluate each "
        "seed's policy without exploration (hard: greedy, both tie rules; soft: softmax) exactly on perturbed "
        "worlds. CSV columns: " + ",".join(ROBUST_COLUMNS) + ". --json prints the replicated verdict.",
    )
    p.add_argument("--env", default="CliffWalking-v1", help="registered grid world (default CliffWalking-v1)")
    p.add_argument("--seeds", type=int, default=10, help="seeds per block K (default 10)")
    p.add_argument("--replicates", type=int, default=2, help="disjoint seed blocks R (default 2)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--betas", default=",".join(f"{b:g}" for b in DEFAULT_BETAS), help="soft Q's betas (default 1,3,10)")
    p.add_argument("--kinds", default=",".join(KINDS), help=f"perturbations (default {','.join(KINDS)})")
    p.add_argument(
        "--ps", default=",".join(f"{x:g}" for x in DEFAULT_PS), help="perturbation levels p (default 0,0.05,...,0.5)"
    )
    p.add_argument("--episodes", type=int, default=1000, help="training episodes per seed (default 1000, the study's)")
    p.add_argument("--out", required=True, help="CSV to write, one row per (agent, seed, kind, p)")
    p.add_argument("--json", action="store_true", help="print the verdict as one JSON object")
    p.set_defaults(handler=run_robust)


def parse_ps(text: str) -> tuple[float, ...]:
    """``"0,0.1,0.2"`` -> (0.0, 0.1, 0.2); ConfigError (one line) for anything not a number."""
    values = []
    for part in (x.strip() for x in text.split(",")):
        try:
            values.append(float(part))
        except ValueError:
            raise ConfigError(f"perturbation level {part!r} is not a number: give levels like 0,0.1,0.2") from None
    return tuple(values)


def config_of(args: argparse.Namespace) -> RobustConfig:
    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    return RobustConfig(
        env=args.env,
        betas=parse_betas(args.betas),
        seeds=args.seeds,
        replicates=args.replicates,
        seed=args.seed,
        kinds=kinds,
        ps=parse_ps(args.ps),
        train=TrainConfig(episodes=args.episodes),
    ).validate()


def run_robust(args: argparse.Namespace) -> int:
    from rlinf.study.robustness import comparisons, mechanism_json, verdict_json

    config = config_of(args)
    writable_target(args.out)
    result = robustness(config)
    write_tables(args.out, ROBUST_COLUMNS, [result.table()])
    if args.json:
        print(json.dumps(_finite({**verdict_json(result), "mechanism": mechanism_json(result)})))
    else:
        for cmp in comparisons(result, "split", "discounted"):
            print(cmp.sentence())
        print(f"wrote {args.out}")
    return 0


def _finite(data):
    """JSON-ready: NaN and infinities become null (strict JSON has neither)."""
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_finite(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data
