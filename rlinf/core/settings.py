"""Numbers an operator sets through the environment (RLINF_MAX_RUNS, …), read once at import.

A value that is not a number, or out of its range, stops the program with one line naming the
variable and what it allows, instead of Python's ``ValueError: invalid literal for int()``
somewhere in an import, or a silently odd server (a negative run cap, a zero-second idle stop)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TypeVar

from rlinf.core.errors import UserError

T = TypeVar("T")
_PROBLEMS: list[SettingError] = []


class SettingError(UserError, ValueError):
    """An RLINF_* environment variable that cannot be used; its message is the one line to show."""


def whole(name: str, default: int, low: int = 1) -> int:
    """The whole number >= ``low`` in variable ``name``, or ``default`` when it is unset or empty."""
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = int(raw)
    except ValueError:
        value = None
    if value is None or value < low:
        raise SettingError(f"{name} must be a whole number >= {low}, got {raw!r}")
    return value


def number(name: str, default: float, low: float = 0.0, *, above: bool = False) -> float:
    """The finite number >= ``low`` (> ``low`` with ``above``) in ``name``, or ``default`` when unset."""
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value < low or (above and value == low):
        raise SettingError(f"{name} must be a number {'>' if above else '>='} {low:g}, got {raw!r}")
    return value


def later(read: Callable[..., T], name: str, default: T, *args: object, **kwargs: object) -> T:
    """``read(name, default, ...)`` for a value read once at import, with an unusable value kept
    for :func:`check` (the default stands in meanwhile): importing never fails, so a server with
    a bad variable keeps serving pages that say so instead of dying after it printed its URL."""
    try:
        return read(name, default, *args, **kwargs)
    except SettingError as exc:
        _PROBLEMS.append(exc)
        return default


def check() -> None:
    """Raise the first SettingError :func:`later` kept, if any: the CLI, every page and every
    training call it first, so nothing runs with a value nobody meant."""
    if _PROBLEMS:
        raise _PROBLEMS[0]
