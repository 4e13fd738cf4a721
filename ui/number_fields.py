"""Number fields that never replace what the user typed, and their checks in the page's words.

A widget with min/max (or an integer widget) that gets a value outside them keeps the typed
text with a red "!" and hands the page its previous value: the run would train with a number
nobody sees. These fields have no bounds and no default in the widget (cleared, a field is
empty, None, never a silent 0); the page checks the value it gets on every run with
:func:`whole` or :func:`number`, which name the field as its label does ("γ", not "gamma"), and
shows one st.error saying what is allowed.
"""

from __future__ import annotations

import math

from rlinf.core.config import ConfigError
from rlinf.core.params import Range
from ui.keep import keep


def field(
    where, label: str, key: str, default: float, allowed: str, step: float = 1.0, fmt: str = "%g"
) -> float | None:
    """A float field kept across pages (``keep``), its allowed values in the help text; None when empty."""
    return where.number_input(
        label, value=None, step=step, format=fmt, key=keep(key, float(default)), help=f"Allowed: {allowed}"
    )


def _given(name: str, value: float | None, allowed: str) -> float:
    if value is None:
        raise ConfigError(f"{name} is empty: give {allowed}")
    return float(value)


def whole(name: str, value: float | None, low: int, high: int) -> int:
    """``value`` as an int if it is a whole number in low..high, else ConfigError (one line)."""
    allowed = f"a whole number in {low:,}..{high:,}"
    value = _given(name, value, allowed)
    if not math.isfinite(value) or value != int(value) or not low <= value <= high:
        raise ConfigError(f"{name} must be {allowed}, got {value:g}")
    return int(value)


def number(name: str, value: float | None, allowed: Range) -> float:
    """``value`` if ``allowed`` holds it, else ConfigError naming the field ``name`` with its range."""
    words = allowed.text if allowed.text.startswith("a ") else f"a number in {allowed.text}"
    value = _given(name, value, words)
    if not allowed.holds(value):
        raise ConfigError(f"{name} must be {words}, got {value:g}")
    return value
