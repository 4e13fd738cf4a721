"""``rlinf solve``: the exact solution (value iteration, soft VI, the exact posterior) of a world."""

from __future__ import annotations

import argparse
import functools
import json

from rlinf.cli.common import write_table
from rlinf.core.config import RANGES, check_beta
from rlinf.core.exact import METHODS, evaluate, soft_policy_value, solve
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.numbers import fmt as format_number
from rlinf.store.export import (
    writable_target,
)


def add_solve(sub) -> None:
    p = sub.add_parser("solve", help="exact solution: value iteration, soft VI or the exact posterior")
    p.add_argument("--env", default="CliffWalking-v1", help="gymnasium id with a P table")
    p.add_argument(
        "--method",
        choices=METHODS,
        default="hard",
        help="hard: value iteration; soft: soft VI (variational); posterior: exact posterior",
    )
    p.add_argument(
        "--beta",
        type=float,
        default=1.0,
        help=f"reward scale for soft/posterior (default 1; allowed: {RANGES['beta']})",
    )
    p.add_argument("--gamma", type=float, default=0.95, help="discount (default 0.95)")
    p.add_argument(
        "--as-printed",
        action="store_true",
        help="the fixed point of the study's appendix updates: the terminal row of Q stays 0, so "
        "V(terminal) = log|A| (soft, posterior) or 0 (hard); hard policy = first-index argmax",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--trace", metavar="FILE", help="also write every sweep to this CSV: method,sweep,state,row,col,v,delta"
    )
    p.set_defaults(handler=_solve)


def _solve(args: argparse.Namespace) -> int:
    check_beta(args.beta)  # the range every other command and page holds (and tests)
    mdp = compile_env(args.env)
    if args.trace:
        writable_target(args.trace)
    sol = solve(mdp, args.method, beta=args.beta, gamma=args.gamma, as_printed=args.as_printed)
    if args.trace:
        _write_trace(args, mdp)
    ev = evaluate(mdp, sol.pi)
    scale = 1.0 if args.method == "hard" else args.beta
    v_end = float(sol.v[mdp.terminal][0]) if mdp.terminal.any() else 0.0  # log|A| for soft as printed, else 0
    achieved = (
        mdp.start
        @ soft_policy_value(mdp, sol.pi, beta=args.beta, gamma=args.gamma, terminal_value=v_end)
        / args.beta
        * scale
    )
    result = {
        "env": args.env,
        "method": args.method,
        "beta": args.beta,
        "gamma": args.gamma,
        "as_printed": args.as_printed,
        "units": "reward" if args.method == "hard" else "beta*reward",
        "v_start": sol.v_start(mdp),
        "policy_soft_value": float(achieved),
        "v_start_reward": sol.v_start(mdp) / scale,
        "policy_soft_value_reward": float(achieved) / scale,
        "expected_return": ev.expected_return,
        "expected_length": ev.expected_length,
        "mean_entropy": ev.mean_entropy,
        "iterations": sol.iterations,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    units = "" if args.method == "hard" else " (beta-scaled units)"
    fmt = functools.partial(format_number, digits=".4f", never="never ends (null)")
    print(f"{args.env} {args.method} beta={args.beta:g} gamma={args.gamma:g}{' as printed' if args.as_printed else ''}")
    print(f"V(start)         {result['v_start']:.4f}{units}")
    print(f"policy achieves  {result['policy_soft_value']:.4f}{units} (its soft value at beta under the true dynamics)")
    print(f"expected return  {fmt(ev.expected_return)}")
    print(f"expected length  {fmt(ev.expected_length)}")
    return 0


def _write_trace(args: argparse.Namespace, mdp: TabularMDP) -> None:
    """The sweeps ``solve`` just made, one CSV row per (sweep, state)."""
    from rlinf.core.dp_steps import TRACE_COLUMNS, start, sweeps, trace_table

    first = start(mdp, args.method, beta=args.beta, as_printed=args.as_printed)  # sweep 0, the same convention
    items = [first, *sweeps(mdp, args.method, beta=args.beta, gamma=args.gamma, as_printed=args.as_printed)]
    write_table(args.trace, TRACE_COLUMNS, trace_table(mdp, items))  # Parquet for a .parquet name
