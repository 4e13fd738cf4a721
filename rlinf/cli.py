"""``python -m rlinf ...``: train, solve and benchmark without the dashboard.

Bad input exits 2 with one line on stderr naming what was wrong; nothing half-written is left.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from rlinf.config import ALGOS, ConfigError, TrainConfig
from rlinf.exact import METHODS, SolverError, evaluate, solve
from rlinf.export import EPISODE_COLUMNS, Q_COLUMNS, CsvError, to_csv_text, write_csv, writable_target
from rlinf.mdp import EnvError, compile_env

USAGE_ERRORS = (ConfigError, EnvError, CsvError, SolverError, ValueError)
"""Errors a user's input can cause: reported in one line, exit status 2."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except USAGE_ERRORS as exc:
        print(f"rlinf {args.command}: error: {exc}", file=sys.stderr)
        return 2


class _Parser(argparse.ArgumentParser):
    """argparse with the house rule for errors: one line on stderr, exit status 2."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python -m rlinf",
        description="Tabular RL as inference: train Q / SARSA / Expected SARSA / soft Q, "
        "solve exactly, benchmark.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_train(sub)
    _add_solve(sub)
    bench = sub.add_parser("bench", help="agent-steps/s of every kernel beside the study's own loop")
    bench.add_argument("--episodes", type=int, default=1000, help="episodes per seed (default 1000)")
    bench.add_argument("--seeds", type=int, default=8, help="seeds for the multi-core rate (default 8)")
    bench.add_argument("--budget", type=float, default=3.0, help="seconds for each study loop (default 3)")
    bench.set_defaults(handler=_bench)
    return parser


def _add_train(sub) -> None:
    d = TrainConfig()
    p = sub.add_parser("train", help="train an agent over seeds and write the episodes CSV",
                       description="Train one algorithm over K seeds; seeds are S, S+1, ..., S+K-1.")  # fmt: skip
    p.add_argument("--env", default=d.env, help=f"gymnasium id with a P table (default {d.env})")
    p.add_argument("--algo", choices=ALGOS, default=d.algo, help="algorithm (default q)")
    p.add_argument("--episodes", type=int, default=d.episodes, help=f"episodes per seed (default {d.episodes})")
    p.add_argument("--seeds", type=int, default=d.seeds, help="number of seeds K (default 1)")
    p.add_argument("--seed", type=int, default=d.seed, help="first seed S (default 0)")
    p.add_argument("--alpha", type=float, default=d.alpha, help=f"step size in (0, 1] (default {d.alpha})")
    p.add_argument("--gamma", type=float, default=d.gamma, help=f"discount in [0, 1] (default {d.gamma})")
    p.add_argument("--eps-start", type=float, default=d.eps_start, help=f"epsilon at episode 0 (default {d.eps_start})")
    p.add_argument("--eps-end", type=float, default=d.eps_end, help=f"epsilon floor (default {d.eps_end})")
    p.add_argument("--eps-decay", type=float, default=d.eps_decay, help=f"epsilon decrease per episode (default {d.eps_decay})")
    p.add_argument("--beta", type=float, default=d.beta, help="reward scale / inverse temperature of soft Q (default 1)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="step cap per episode (default: the env's registered limit, else 10000)")  # fmt: skip
    p.add_argument("--out", required=True, help="episodes CSV to write")
    p.add_argument("--q-out", help="also write the final Q-table CSV here")
    p.add_argument("--run-id", help="run id in the CSV (default: derived from the config)")
    p.set_defaults(handler=_train)


def _add_solve(sub) -> None:
    p = sub.add_parser("solve", help="exact solution: value iteration, soft VI or the exact posterior")
    p.add_argument("--env", default="CliffWalking-v1", help="gymnasium id with a P table")
    p.add_argument("--method", choices=METHODS, default="hard",
                   help="hard: value iteration; soft: soft VI (variational); posterior: exact posterior")  # fmt: skip
    p.add_argument("--beta", type=float, default=1.0, help="reward scale for soft/posterior (default 1)")
    p.add_argument("--gamma", type=float, default=0.95, help="discount (default 0.95)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_solve)


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rlinf.training import train

    config = TrainConfig(
        env=args.env, algo=args.algo, episodes=args.episodes, seeds=args.seeds, seed=args.seed,
        alpha=args.alpha, gamma=args.gamma, eps_start=args.eps_start, eps_end=args.eps_end,
        eps_decay=args.eps_decay, beta=args.beta, max_steps=args.max_steps,
    ).validate()  # fmt: skip
    writable_target(args.out)
    if args.q_out:
        writable_target(args.q_out)
    bar = tqdm(total=config.episodes, unit="ep", file=sys.stderr, disable=not sys.stderr.isatty())

    def progress(run) -> bool:
        bar.update(run.episodes_done - bar.n)
        return True

    run = train(config, run_id=args.run_id, on_chunk=progress)
    bar.close()
    write_csv(args.out, to_csv_text(EPISODE_COLUMNS, run.episode_table()))
    if args.q_out:
        write_csv(args.q_out, to_csv_text(Q_COLUMNS, run.q_table()))
    returns = run.history.returns[:, : run.history.n]
    tail = returns[:, -min(100, returns.shape[1]) :].mean()
    print(f"{run.run_id}: {config.seeds} seed(s) x {run.episodes_done} episodes; "
          f"mean return of the last 100 episodes {tail:.2f}; wrote {args.out}")  # fmt: skip
    return 0


def _solve(args: argparse.Namespace) -> int:
    mdp = compile_env(args.env)
    sol = solve(mdp, args.method, beta=args.beta, gamma=args.gamma)
    ev = evaluate(mdp, sol.pi)
    result = {
        "env": args.env,
        "method": args.method,
        "beta": args.beta,
        "gamma": args.gamma,
        "v_start": sol.v_start(mdp),
        "expected_return": ev.expected_return,
        "expected_length": ev.expected_length,
        "mean_entropy": ev.mean_entropy,
        "iterations": sol.iterations,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    units = "" if args.method == "hard" else " (beta-scaled units)"
    fmt = lambda x: "never ends (null)" if x is None else f"{x:.4f}"  # noqa: E731
    print(f"{args.env} {args.method} beta={args.beta:g} gamma={args.gamma:g}")
    print(f"V(start)         {result['v_start']:.4f}{units}")
    print(f"expected return  {fmt(ev.expected_return)}")
    print(f"expected length  {fmt(ev.expected_length)}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from rlinf.bench import main as bench_main

    bench_main(episodes=args.episodes, seeds=args.seeds, budget_s=args.budget)
    return 0
