"""A run's change events: α, β or ε set to a new value, or a cell of its grid edited, from an episode on.

One typed record from the live run (rlinf.live) through the run store (a row of its ``events``
table: episode, param, value; :meth:`Event.row` and :meth:`Event.from_row` are the only
conversions) to the labels, the run library, resuming and the learning-curve markers.
"""

from __future__ import annotations

import json
import numbers
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import numpy as np

from rlinf.core.envs import CellEdit

EDIT = "edit"
"""The ``param`` of a grid edit; its ``value`` is the :class:`CellEdit` as JSON (as stored)."""


@dataclass(frozen=True)
class Event:
    """From ``episode`` on, ``param`` (alpha, beta, epsilon, or :data:`EDIT`) has ``value``."""

    episode: int
    """The episode (counted per seed) the change took effect at."""
    param: str
    value: float | str
    """The new value; for an edit, the cell edit as JSON."""

    def __post_init__(self) -> None:
        value = self.value.item() if isinstance(self.value, np.generic) else self.value
        episode = self.episode
        if isinstance(value, bool) or not isinstance(value, (numbers.Real, str)):
            raise ValueError(f"an event's value must be a number or text, got {self.value!r}")
        if isinstance(episode, bool) or not isinstance(episode, numbers.Integral) or not isinstance(self.param, str):
            raise ValueError(f"an event needs a whole episode and a param name, got {episode!r}, {self.param!r}")
        object.__setattr__(self, "value", value)  # numpy scalars stored as Python's, as SQLite takes them
        object.__setattr__(self, "episode", int(episode))

    @classmethod
    def tweak(cls, episode: int, param: str, value: float) -> Event:
        """α, β or ε fixed at ``value`` from ``episode`` on."""
        return cls(episode, param, float(value))

    @classmethod
    def edit(cls, episode: int, edit: CellEdit) -> Event:
        """A grid cell changed from ``episode`` on."""
        return cls(episode, EDIT, json.dumps(asdict(edit)))

    @property
    def is_edit(self) -> bool:
        return self.param == EDIT

    def cell_edit(self) -> CellEdit:
        """The edit an :data:`EDIT` event records (ValueError or TypeError if its JSON is damaged)."""
        return CellEdit(**json.loads(self.value))

    def row(self) -> tuple[int, str, float | str]:
        """The run store's columns (episode, param, value), in order."""
        return self.episode, self.param, self.value

    @classmethod
    def from_row(cls, row: tuple[int, str, float | str]) -> Event:
        return cls(*row)


def trail(events: Iterable[Event], param: str, first: list[float]) -> list[float]:
    """``first`` followed by each new value ``param`` was set to, in turn (a repeat is one value)."""
    values = list(first)
    for event in events:
        if event.param == param and float(event.value) not in values[-1:]:
            values.append(float(event.value))
    return values
