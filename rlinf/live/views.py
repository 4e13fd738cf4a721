"""What callers of the run manager hold: read-only snapshots, job slots, tweak results, refusals."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from rlinf.core.algorithms import Hyper
from rlinf.core.config import RANGES, ConfigError, TrainConfig, check_beta
from rlinf.core.errors import UserError
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.core.labels import PARAM_SYMBOLS
from rlinf.core.mdp import TabularMDP
from rlinf.core.training import episode_table, q_table


class RunHost(Protocol):
    """What a run and a slot need of the manager that holds them (the manager is the only one):
    declared here so that runs and slots do not import the manager that imports them."""

    def is_idle(self, run: Any) -> bool: ...
    def save_status(self, run: Any) -> None: ...
    def save_chunk(self, run: Any, final: bool = False) -> None: ...
    def active(self) -> list[Any]: ...
    def _release(self, slot: Slot) -> None: ...


class CapacityError(UserError, RuntimeError):
    """The server-wide cap on concurrent runs, or this session's share of it, is reached."""


class NotOwnerError(UserError, PermissionError):
    """A control request for a run without its capability: the run is read-only to the caller."""


def _new_token() -> str:
    return secrets.token_urlsafe(18)


class Slot:
    """A training slot held by work that is not a LiveRun (a β sweep, a fine-tuning): counted
    against the server cap and its session's share until released."""

    def __init__(self, manager: RunHost, what: str, address: str | None = None) -> None:
        self.token = _new_token()
        """The slot's capability: counts towards the share of the session that holds it."""
        self.what = what
        self.address = address
        """The client address that holds it (counts towards that address's share)."""
        self._manager = manager
        self.revoked = False
        """The server is shutting down: the work should stop at its next check (ui.jobs sets
        the job's cancel flag then)."""

    def release(self) -> None:
        self._manager._release(self)


@dataclass(frozen=True)
class Snapshot:
    """A consistent, read-only view of a run for drawing (safe to hold on any thread)."""

    run_id: str
    label: str
    config: TrainConfig
    status: str
    error: str | None
    warning: str | None
    hyper: Hyper
    history: History
    q: np.ndarray
    visits: np.ndarray
    mdp: TabularMDP
    events: tuple[Event, ...]
    world_rev: int
    steps_per_s: float | None
    """Agent-steps per second of kernel time, None until a chunk after the first (which may
    include loading the compiled kernel) has been timed."""
    stopping: bool = False
    """Stop was asked for and the run has not ended yet (it ends within about a thousand steps)."""

    @property
    def episodes_done(self) -> int:
        return self.history.n

    @property
    def q_mean(self) -> np.ndarray:
        """The Q-table averaged over seeds (what the pictures and the exact check draw)."""
        return self.q.mean(axis=0)

    @property
    def visits_total(self) -> np.ndarray:
        """State visits summed over seeds."""
        return self.visits.sum(axis=0)

    def episode_table(self) -> dict[str, np.ndarray]:
        """The run so far in the episodes-CSV contract."""
        return episode_table(self.run_id, self.config, self.hyper.gamma, self.history)

    def q_table(self) -> dict[str, np.ndarray]:
        """The latest Q-tables in the Q-table-CSV contract."""
        return q_table(self.run_id, self.config, self.q, self.mdp)


@dataclass(frozen=True)
class TweakResult:
    """What :meth:`LiveRun.apply_tweak` sent, in words the page shows as they are."""

    sent: dict[str, float | None]
    """Each value that differed from the run's and was sent ("speed": episodes/s, None for max)."""
    message: str
    events_before: int
    """The run's events when the tweak was sent: if a stop comes first, none are added."""
    awaits_chunk: bool
    """β, ε or α was sent: it takes effect (as an event) at the run's next chunk."""

    @property
    def said(self) -> str:
        return _said(self.sent)


def _said(values: dict[str, float | None]) -> str:
    """'β → 10, speed → max': each value named as the tweak panel's field is."""
    return ", ".join(f"{PARAM_SYMBOLS.get(n, n)} → {'max' if v is None else format(v, 'g')}" for n, v in values.items())


def _check_tweak(name: str, value: float) -> None:
    """ConfigError (one line, the value named as its field is) for a tweak out of its range."""
    if name == "beta":
        check_beta(value, "β")
    elif not (0 < value <= 1 if name == "alpha" else 0 <= value <= 1):
        raise ConfigError(f"{PARAM_SYMBOLS[name]} must be in {RANGES[name]}, got {value:g}")
