"""The number format every caption and chart shares (docs/reading.md): the minus sign, thousands
separated, no exponent on a chart, and a start's expected duration in words."""

from __future__ import annotations

import math

from rlinf.core.numbers import MINUS, drawn, duration, fmt
from rlinf.live.timing import LONG_START_S, start_duration


def test_people_read_a_minus_sign_never_a_hyphen():
    assert fmt(-20000.0) == "−20,000.0" and fmt(-50.5) == "−50.5"
    assert drawn(-20000.0) == "−20,000" and drawn(-4.4) == "−4.4"
    assert "-" not in fmt(-3.2e7) and fmt(-3.2e7).startswith(MINUS)
    assert fmt(math.nan) == "never ends" and drawn(math.inf) == ""


def test_a_drawn_number_has_three_significant_digits_and_no_exponent():
    assert drawn(1e-6) == "0.000001"  # the solvers' threshold, once "1e-06"
    assert drawn(3.14159) == "3.14" and drawn(-0.07) == "−0.07" and drawn(1234.5) == "1,234"
    assert drawn(1e12) == "1,000,000,000,000"  # a β-sweep tick a student reads, not "1T"


def test_a_duration_reads_as_people_say_it():
    assert duration(20) == "≈ 20 s" and duration(250) == "≈ 4 min 10 s"
    assert duration(5 * 3600 + 33 * 60) == "≈ 5 h 33 min" and duration(2 * 86400 + 3 * 3600) == "≈ 2 d 3 h"


def test_a_large_start_says_its_duration_and_warns():
    text, long = start_duration(1_000_000, 50.0)
    assert text == "1,000,000 episodes ≈ 5 h 33 min at 50 episodes/s" and long
    text, long = start_duration(1000, 50.0)
    assert text == "1,000 episodes ≈ 20 s at 50 episodes/s" and not long
    assert start_duration(int(LONG_START_S * 10), 10.0)[1] is False  # exactly the limit: no warning
    assert start_duration(1000, None) == ("1,000 episodes at full speed: as fast as the machine goes", False)
