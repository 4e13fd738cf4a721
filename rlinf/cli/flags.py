"""CLI flags generated from a config dataclass's fields, declared once.

As CleanRL does with tyro: each field's spec (or docstring) is its ``--help`` text, its type the flag's
type, its default the flag's default; ``train`` and ``sweep`` share TrainConfig's flags, ``goals``
and ``finetune`` MultiGoalConfig's (under the flag names those commands have always had).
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
from rlinf.core.params import params_of


@functools.cache
def field_docs(cls: type = TrainConfig) -> dict[str, str]:
    """Each field's one line of help: its spec's (rlinf.core.params) where it has one, else the
    docstring under the field, read from the class's source."""
    specs = params_of(cls)
    if specs:
        return {name: spec.doc for name, spec in specs.items()}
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


def add_field_flags(
    parser: argparse.ArgumentParser,
    cls: type,
    flags: typing.Mapping[str, str],
    *,
    ranges: typing.Mapping[str, str] | None = None,
    choices: typing.Mapping[str, typing.Sequence[str]] | None = None,
    notes: typing.Mapping[str, str] | None = None,
    metavars: typing.Mapping[str, str] | None = None,
) -> None:
    """``--flag`` for each ``flag: field`` of the dataclass ``cls`` (MultiGoalConfig's commands name
    some fields differently): its type and default are the field's, its help the field's docstring
    with the field's range (``ranges``) and ``notes``; the value lands in ``args.<field>``."""
    base, hints = cls(), typing.get_type_hints(cls)
    ranges, choices, notes, metavars = ranges or {}, choices or {}, notes or {}, metavars or {}
    for flag, name in flags.items():
        default = getattr(base, name)
        words = field_docs(cls)[name].rstrip(".")
        if name in ranges:
            words += f", {ranges[name]}"
        if name in notes:
            words += f"; {notes[name]}"
        shown = f"{default:g}" if isinstance(default, float) else default
        kind = next(t for t in (int, float, str) if t is hints[name])
        metavar = metavars.get(name) or (None if name in choices else flag.replace("-", "_").upper())
        parser.add_argument(
            "--" + flag,
            dest=name,
            type=kind,
            default=default,
            choices=choices.get(name),
            metavar=metavar,
            help=f"{words} (default {shown})",
        )
