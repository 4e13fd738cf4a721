"""``python -m rlinf ...``: train, solve, study and manage runs without the dashboard.

Bad input exits 2 with one line on stderr naming what was wrong; nothing half-written is left.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from rlinf.cli import demos as cli_demos
from rlinf.cli.common import USAGE_ERRORS
from rlinf.cli.multigoal import add_multigoal
from rlinf.cli.presets import add_presets
from rlinf.cli.robust import add_robust
from rlinf.cli.runs import add_runs
from rlinf.cli.solve import add_solve
from rlinf.cli.sweep import add_sweep
from rlinf.cli.train import add_train
from rlinf.deep.cli import add_parser as add_deep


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
        prog="rlinf" if os.path.basename(sys.argv[0]) == "rlinf" else "python -m rlinf",
        description="Tabular RL as inference: train Q / SARSA / Expected SARSA / soft Q, solve exactly, run the study.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_train(sub)
    add_solve(sub)
    add_sweep(sub)
    add_runs(sub)
    add_multigoal(sub)
    add_presets(sub)
    add_robust(sub)
    cli_demos.add_commands(sub)
    add_deep(sub)
    return parser
