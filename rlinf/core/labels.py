"""Run labels that follow the live values: what a legend, a picker or a table calls a run.

A run tweaked from β 1 to 10 is "Soft Q-learning β 1→10", not "Soft Q-learning β=1": the label
is computed from the run's starting config and its change events, never kept from the start.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence

from rlinf.core.config import TrainConfig
from rlinf.core.events import Event, trail

ALGO_NAMES = {
    "q": "Q-learning",
    "sarsa": "SARSA",
    "expected_sarsa": "Expected SARSA",
    "soft": "Soft Q-learning",
}
"""The one human name of each algorithm (pages, legends, the run library, its filter)."""
PARAM_SYMBOLS = {"beta": "β", "epsilon": "ε", "alpha": "α"}
"""How a tweaked parameter is written in a label."""
MAX_TRAIL = 3
"""Values shown per parameter (first, …, last) before the middle ones are elided."""


def default_label(config: TrainConfig) -> str:
    """The name a run gets when nobody names it: algorithm, β for soft ones, the mode."""
    beta = f" β={config.beta:g}" if config.uses_beta else ""
    return f"{ALGO_NAMES[config.algo]}{beta}{_mode(config)}"


def run_label(config: TrainConfig, events: Iterable[Event], custom: str = "") -> str:
    """The label of a run as it is now: ``custom`` (or the default name) plus what changed.

    ``config`` is the config the run started from; ``events`` its changes since.
    """
    events = list(events)
    # ε follows a schedule until its first tweak, so its trail starts at the first fixed value.
    trails = {p: trail(events, p, [] if p == "epsilon" else [_initial(config, p)]) for p in PARAM_SYMBOLS}
    edits = sum(e.is_edit for e in events)
    if custom:
        head = custom
    elif config.uses_beta and len(trails["beta"]) > 1:
        head = f"{ALGO_NAMES[config.algo]} β {_trail(trails['beta'])}{_mode(config)}"
    else:
        head = default_label(config)
    parts = [head]
    for param, values in trails.items():
        if param == "epsilon" and values:
            parts.append(f"ε→{_trail(values)}")
        elif len(values) > 1 and (custom or param != "beta" or not config.uses_beta):
            parts.append(f"{PARAM_SYMBOLS[param]} {_trail(values)}")
    if edits:
        parts.append(f"world edited ×{edits}")
    return " · ".join(parts)


def changes_summary(events: Iterable[Event]) -> str:
    """'β, ε tweaked · world edited ×2' — what a run had done to it, for tables ('' if nothing)."""
    events = list(events)
    params = [PARAM_SYMBOLS[p] for p in PARAM_SYMBOLS if any(e.param == p for e in events)]
    edits = sum(e.is_edit for e in events)
    parts = [f"{', '.join(params)} tweaked"] if params else []
    if edits:
        parts.append(f"world edited ×{edits}")
    return " · ".join(parts)


def distinct(labels: Sequence[str], run_ids: Sequence[str]) -> list[str]:
    """The labels, with the end of the run id added where two runs would share one."""
    counts = Counter(labels)
    return [f"{label} · {run_id[-6:]}" if counts[label] > 1 else label for label, run_id in zip(labels, run_ids)]


def _initial(config: TrainConfig, param: str) -> float:
    return {"beta": config.beta, "alpha": config.alpha}[param]


def _trail(values: list[float]) -> str:
    shown = values if len(values) <= MAX_TRAIL else [values[0], "…", values[-1]]
    return "→".join(v if isinstance(v, str) else f"{v:g}" for v in shown)


def _mode(config: TrainConfig) -> str:
    return " (as printed)" if getattr(config, "as_printed", False) else ""
