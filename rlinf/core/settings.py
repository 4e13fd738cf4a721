"""Numbers an operator sets through the environment (RLINF_MAX_RUNS, …), read once at import.

A value that is not a number, or out of its range, stops the program with one line naming the
variable and what it allows, instead of Python's ``ValueError: invalid literal for int()``
somewhere in an import, or a silently odd server (a negative run cap, a zero-second idle stop)."""

from __future__ import annotations

import math
import os


class SettingError(ValueError):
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
