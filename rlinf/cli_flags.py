"""CLI flags generated from TrainConfig's fields and their docstrings, declared once.

As CleanRL does with tyro: each field's one-line docstring is its ``--help`` text, its type the
flag's type, its default the flag's default; ``train`` and ``sweep`` share the same flags.
"""

from __future__ import annotations

import argparse
import ast
import functools
import inspect
import itertools
import textwrap
import typing

from rlinf.core.config import ALGOS, RANGES, TrainConfig


@functools.cache
def field_docs(cls: type = TrainConfig) -> dict[str, str]:
    """The docstring under each field of a dataclass, read from its source (one line each)."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    docs = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.replace("``", "").split())
    return docs


def add_config_flags(
    parser: argparse.ArgumentParser,
    names: typing.Sequence[str],
    *,
    defaults: dict | None = None,
    notes: dict | None = None,
) -> None:
    """``--name`` for each TrainConfig field in ``names`` (underscores become dashes).

    ``defaults`` overrides a field's default for this command; ``notes`` adds to its help.
    """
    base, hints = TrainConfig(), typing.get_type_hints(TrainConfig)
    defaults, notes = defaults or {}, notes or {}
    for name in names:
        default = defaults.get(name, getattr(base, name))
        hint = hints[name]
        words = field_docs()[name].rstrip(".")
        if name in RANGES and RANGES[name] not in words:
            words += f"; allowed: {RANGES[name]}"
        if name in notes:
            words += f"; {notes[name]}"
        flag = "--" + name.replace("_", "-")
        if hint is bool:
            parser.add_argument(flag, action="store_true", help=words)
            continue
        kind = next(t for t in (int, float, str) if t is hint or t in typing.get_args(hint))
        shown = "see above" if default is None else default
        parser.add_argument(
            flag,
            type=kind,
            default=default,
            choices=ALGOS if name == "algo" else None,
            help=f"{words} (default {shown})",
        )


def config_from_args(args: argparse.Namespace, names: typing.Sequence[str], **fixed) -> TrainConfig:
    """The TrainConfig the flags ``names`` describe (not validated), with ``fixed`` fields set."""
    return TrainConfig(**{name: getattr(args, name) for name in names}, **fixed)
