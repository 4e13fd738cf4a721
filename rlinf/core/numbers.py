"""How a measured quantity is written for people: one formatter for every caption and report,
one for every drawn number (ticks, cells, annotations), both with the minus sign "−" (U+2212),
never the hyphen-minus, and thousands separated (docs/reading.md says the rule)."""

from __future__ import annotations

import math

import numpy as np

MINUS = "\u2212"
"""The minus sign every number a person reads is written with (a hyphen-minus is narrower and
reads as a dash: "-20,000" beside "−20,000" looks like two formats)."""


def minus(text: str) -> str:
    """``text`` with every hyphen-minus of a number (a sign, an exponent's) as the minus sign."""
    return text.replace("-", MINUS)


def fmt(x: float | None, digits: str = ".1f", *, never: str = "never ends") -> str:
    """``x`` with thousands separators (scientific from a million on); None or NaN, the value of
    a policy that may never end, spelt out as ``never``."""
    if x is None or not math.isfinite(x):
        return never
    return minus(f"{x:,{digits}}" if abs(x) < 1e6 else f"{x:.2e}")


def drawn(x: float, digits: int = 3) -> str:
    """A number drawn on a chart (a tick, an annotation, a colour bar's end): ``digits``
    significant digits, whole numbers from 1,000 on, never an exponent ("0.000001", not "1e-06"),
    thousands separated; "" for NaN or infinity (nothing to draw)."""
    if not math.isfinite(x):
        return ""
    if abs(x) >= 1000 or x == round(x):
        return minus(f"{x:,.0f}")
    text = np.format_float_positional(float(x), precision=digits, unique=False, fractional=False, trim="-")
    return minus(text.rstrip("."))


def duration(seconds: float) -> str:
    """A wait as a person says it: "≈ 20 s", "≈ 4 min 10 s", "≈ 5 h 33 min", "≈ 2 d 3 h"."""
    s = max(0, round(seconds))
    if s < 60:
        return f"≈ {s} s"
    if s < 3600:
        return f"≈ {s // 60} min" + (f" {s % 60} s" if s % 60 else "")
    m = round(s / 60)
    if m < 24 * 60:
        return f"≈ {m // 60} h" + (f" {m % 60} min" if m % 60 else "")
    h = round(s / 3600)
    return f"≈ {h // 24} d" + (f" {h % 24} h" if h % 24 else "")
