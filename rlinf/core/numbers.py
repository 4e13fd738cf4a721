"""How a measured quantity is written for people: one formatter for every caption and report."""

from __future__ import annotations

import math


def fmt(x: float | None, digits: str = ".1f", *, never: str = "never ends") -> str:
    """``x`` with thousands separators (scientific from a million on); None or NaN, the value of
    a policy that may never end, spelt out as ``never``."""
    if x is None or not math.isfinite(x):
        return never
    return f"{x:,{digits}}" if abs(x) < 1e6 else f"{x:.2e}"
