"""One spec per training parameter: its label, symbol, help text and allowed range, declared
once on :class:`rlinf.core.config.TrainConfig`'s fields and read by the Train page's form, the
CLI's flags, the tweak panel and validation alike (change a default or a range there, and all
four follow)."""

from __future__ import annotations

import math
from dataclasses import Field, dataclass, field
from typing import Any

from rlinf.core.errors import BadValue


@dataclass(frozen=True)
class Range:
    """Allowed values: ``low``..``high`` with open or closed ends, or whole numbers only."""

    low: float
    high: float = math.inf
    open_low: bool = False
    whole: bool = False
    open_high: bool = False
    shown: str = ""
    """The text to show instead of the derived one (a bound better written without commas)."""

    @property
    def text(self) -> str:
        """How every page, flag and message writes the range: "(0, 1]", "1..1,000", "a finite
        number >= 0"."""
        if self.shown:
            return self.shown
        if self.whole:
            return f"{int(self.low):,}..{int(self.high):,}"
        if math.isinf(self.high):
            return f"a finite number {'>' if self.open_low else '>='} {self.low:g}"
        return f"{'(' if self.open_low else '['}{self.low:g}, {self.high:g}{')' if self.open_high else ']'}"

    def holds(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        if self.whole and value != int(value):
            return False
        above = value > self.low if self.open_low else value >= self.low
        return above and (value < self.high if self.open_high else value <= self.high)

    def check(self, value: Any, name: str, error: type[Exception] = BadValue) -> None:
        """``error`` (one line, the value named ``name``) unless ``value`` is allowed."""
        if not self.holds(value):
            verb = "be" if math.isinf(self.high) and not self.whole else "be in"
            raise error(f"{name} must {verb} {self.text}, got {value}")


@dataclass(frozen=True)
class Param:
    """What a form, a flag and a message need to know of one parameter."""

    label: str
    """The form's label, e.g. "α (step size)"."""
    symbol: str
    """How a message or a tweak names it: "α", "ε start"."""
    doc: str
    """One line of help: the flag's help and the field's tooltip."""
    range: Range | None = None
    step: float = 1.0
    """The form's step (its +/- buttons)."""
    flag: str = ""
    """How a CLI message names it (default: the field name with dashes)."""
    choices: tuple = ()
    """The allowed values of a parameter that is one of a few names (empty: ``range`` or any)."""


def param(default: Any, *, label: str, symbol: str = "", doc: str, range: Range | None = None, **more: Any) -> Any:
    """A dataclass field carrying its :class:`Param` in ``metadata["param"]``."""
    spec = Param(label=label, symbol=symbol or label, doc=doc, range=range, **more)
    return field(default=default, metadata={"param": spec})


def params_of(cls: type) -> dict[str, Param]:
    """The specs of a dataclass's fields that have one, in field order."""
    fields: dict[str, Field] = cls.__dataclass_fields__  # type: ignore[attr-defined]
    return {name: f.metadata["param"] for name, f in fields.items() if "param" in f.metadata}
