"""Number fields that never replace what the user typed.

A widget with min/max (or an integer widget) that gets a value outside them keeps the typed
text with a red "!" and hands the page its previous value: the run would train with a number
nobody sees. These fields have no bounds; the page checks the value it gets and shows one
st.error saying what is allowed.
"""

from __future__ import annotations

import math

from rlinf.core.config import ConfigError
from ui.keep import keep


def field(where, label: str, key: str, default: float, allowed: str, step: float = 1.0, fmt: str = "%g") -> float:
    """A float field kept across pages (``keep``), its allowed values in the help text."""
    return where.number_input(label, step=step, format=fmt, key=keep(key, float(default)), help=f"Allowed: {allowed}")


def whole(name: str, value: float, low: int, high: int) -> int:
    """``value`` as an int if it is a whole number in low..high, else ConfigError (one line)."""
    if not math.isfinite(value) or value != int(value) or not low <= value <= high:
        raise ConfigError(f"{name} must be a whole number in {low:,}..{high:,}, got {value:g}")
    return int(value)
