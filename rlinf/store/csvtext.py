"""CSV text of a column table, formatted column by column: the bytes ``csv.writer`` gives, fast.

Formatting cell by cell (a Python call per cell through ``csv.writer``) costs about ten times
the training it records. Here each column becomes its cells in one pass (``float.__repr__``
over a list, text formatted once per distinct value) and rows are joined at the end. The
result is the old contract byte for byte: floats in shortest round-trip form, NaN empty,
integers and booleans as Python prints them, text quoted as ``csv.QUOTE_MINIMAL`` quotes it.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np


def _quoting_chars() -> tuple[str, ...]:
    """The characters that make csv.writer (QUOTE_MINIMAL, lineterminator \\n) quote a field,
    asked of csv.writer itself (a lone \\r is quoted by some Python versions, not by others)."""
    found = []
    for ch in (",", '"', "\n", "\r", "\t", " ", "'"):
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([ch, ""])
        if buffer.getvalue().startswith('"'):
            found.append(ch)
    return tuple(found)


_NEEDS_QUOTES = _quoting_chars()


def csv_rows(columns: Sequence[str], table: Mapping[str, np.ndarray], text_cell: Callable[[str], str] = str) -> str:
    """The rows of ``table`` (no header) as CSV lines ending in ``\\n``; ``text_cell`` maps
    each text cell before quoting (export uses it to neutralise spreadsheet formulas)."""
    cells = [_cells(np.asarray(table[c]), text_cell) for c in columns]
    if not cells or not cells[0]:
        return ""
    if len(cells) == 1:  # csv.writer quotes a lone empty field so the row is not blank
        return "".join((c or '""') + "\n" for c in cells[0])
    return "\n".join(map(",".join, zip(*cells))) + "\n"


def _quoted(text: str) -> str:
    """``text`` as one CSV field (QUOTE_MINIMAL, doubled quotes)."""
    if any(ch in text for ch in _NEEDS_QUOTES):
        return '"' + text.replace('"', '""') + '"'
    return text


def _cells(values: np.ndarray, text_cell: Callable[[str], str]) -> list[str]:
    values = values.ravel()
    if values.dtype.kind == "f":
        if np.isnan(values).all():
            return [""] * values.size
        return _by_value(values, _floats, exact=not np.signbit(values[values == 0]).any())
    if values.dtype.kind in "iub":
        return _by_value(values, lambda v: list(map(str, v)), exact=True)
    cells = values.tolist()
    if cells and type(cells[0]) is str and cells.count(cells[0]) == len(cells):  # one run's id, env
        return [_quoted(text_cell(cells[0]))] * len(cells)
    if set(map(type, cells)) == {str}:  # text repeats (run ids, env names): format each once
        memo = {v: _quoted(text_cell(v)) for v in set(cells)}
        return list(map(memo.__getitem__, cells))
    return list(map(_any_cell(text_cell), cells))


def _any_cell(text_cell: Callable[[str], str]) -> Callable[[object], str]:
    """The cell of a value in a mixed column, as ``export`` formatted it cell by cell."""

    def cell(value) -> str:
        if isinstance(value, float):
            return "" if math.isnan(value) else repr(value)
        return _quoted(text_cell(value) if isinstance(value, str) else str(value))

    return cell


def _by_value(values: np.ndarray, fmt: Callable[[list], list[str]], exact: bool) -> list[str]:
    """``fmt`` over the cells, or over the distinct values only when they repeat a lot (ε, α, γ,
    seeds, episode numbers); ``exact`` False where np.unique would merge -0.0 into 0.0."""
    if exact and values.size >= 1024:
        distinct, inverse = np.unique(values, return_inverse=True)
        if 4 * distinct.size <= values.size:
            return np.array(fmt(distinct.tolist()), dtype=object)[inverse].tolist()
    return fmt(values.tolist())


def _floats(values: list[float]) -> list[str]:
    """Shortest round-trip form, NaN empty."""
    return ["" if math.isnan(v) else repr(v) for v in values]
