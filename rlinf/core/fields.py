"""One form field's value checked on its own, in the words of the field's label: what a page
shows under the field on every run, whatever order its commit and a button's click arrive in.

TrainConfig.validate checks a whole config and names fields as the CLI spells them
("alpha"); a page names them as its labels do ("α", the spec's symbol, rlinf.core.config.PARAMS),
and must say so before any Start. A field may be empty (None, or blank text): that is an error
too, never a silent 0."""

from __future__ import annotations

import math

from rlinf.core.config import MAX_STEP_CAP, PARAMS, ConfigError

ALLOWED = {key: spec.range.text for key, spec in PARAMS.items() if spec.range is not None}
ALLOWED["max_steps"] = f"0 (the env's default) or 1..{MAX_STEP_CAP:,}"
"""What each field allows, in words (the form's step cap 0 means the env's default)."""


def _must(key: str) -> str:
    """'a number in (0, 1]', or the range itself when it is a phrase ('a finite number >= 0')."""
    allowed, whole = ALLOWED[key], PARAMS[key].range.whole
    return allowed if allowed.startswith("a ") else f"{'a whole number' if whole else 'a number'} in {allowed}"


def check_field(key: str, value: object) -> float:
    """``value`` of the form field ``key`` (a number, text as typed, or None for an empty field)
    as a float if allowed, else ConfigError naming the field as its label does, with its range."""
    spec = PARAMS[key]
    shown = spec.symbol.lower() if spec.symbol == spec.label else spec.symbol  # "Seeds" -> "seeds"
    if value is None or (isinstance(value, str) and not value.strip()):
        raise ConfigError(f"{shown} is empty: give {_must(key)}")
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise ConfigError(f"{shown} must be {_must(key)}, got {value.strip()!r}") from None
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{shown} must be {_must(key)}, got {value!r}")
    else:
        number = float(value)
    allowed = spec.range.holds(number) or (key == "max_steps" and number == 0)
    if not math.isfinite(number) or not allowed:
        got = str(int(number)) if number.is_integer() and abs(number) < 1e16 else f"{number:g}"
        got = repr(value.strip()) if isinstance(value, str) else got  # text is quoted as typed
        raise ConfigError(f"{shown} must be {_must(key)}, got {got}")
    return number
