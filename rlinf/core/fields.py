"""One form field's value checked on its own, in the words of the field's label: what a page
shows under the field on every run, whatever order its commit and a button's click arrive in.

TrainConfig.validate checks a whole config and names fields as the CLI spells them
("alpha"); a page names them as its labels do ("α"), and must say so before any Start."""

from __future__ import annotations

import math

from rlinf.core.config import MAX_EPISODES, MAX_SEED, MAX_SEEDS, MAX_STEP_CAP, RANGES, ConfigError

_RULES = {  # range key -> (allowed?, must be whole)
    "alpha": (lambda v: 0 < v <= 1, False),
    "gamma": (lambda v: 0 <= v <= 1, False),
    "eps_start": (lambda v: 0 <= v <= 1, False),
    "eps_end": (lambda v: 0 <= v <= 1, False),
    "eps_decay": (lambda v: v >= 0, False),
    "max_steps": (lambda v: 0 <= v <= MAX_STEP_CAP, True),
    "seed": (lambda v: 0 <= v <= MAX_SEED, True),
    "seeds": (lambda v: 1 <= v <= MAX_SEEDS, True),
    "episodes": (lambda v: 1 <= v <= MAX_EPISODES, True),
}
ALLOWED = {**RANGES, "max_steps": f"0 (the env's default) or 1..{MAX_STEP_CAP:,}"}
"""What each field allows, in words (the step cap's 0 means the env's default)."""


def _must(kind: str, key: str) -> str:
    """'a number in (0, 1]', or the range itself when it is a phrase ('a finite number >= 0')."""
    allowed = ALLOWED[key]
    return allowed if allowed.startswith("a ") else f"{kind} in {allowed}"


def check_field(key: str, value: object, shown: str) -> float:
    """``value`` of the field ``key`` (a number, text as typed, or None for an empty field) as a
    float if allowed, else ConfigError naming the field ``shown`` (its label's words) and its range."""
    allowed, whole = _RULES[key]
    kind = "a whole number" if whole else "a number"
    if value is None or (isinstance(value, str) and not value.strip()):
        raise ConfigError(f"{shown} is empty: give {_must(kind, key)}")
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise ConfigError(f"{shown} must be {_must(kind, key)}, got {value.strip()!r}") from None
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{shown} must be {_must(kind, key)}, got {value!r}")
    else:
        number = float(value)
    if not math.isfinite(number) or not allowed(number) or (whole and number != int(number)):
        got = str(int(number)) if number.is_integer() and abs(number) < 1e16 else f"{number:g}"
        got = repr(value.strip()) if isinstance(value, str) else got  # text is quoted as typed
        raise ConfigError(f"{shown} must be {_must(kind, key)}, got {got}")
    return number
