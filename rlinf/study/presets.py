"""The study's Fig. 3.4 and Fig. 3.5 as presets, and their last-100 returns in both modes.

Each preset is Q-learning beside soft Q-learning at one β on CliffWalking-v1 with the study's
settings (TrainConfig's defaults: α 0.8, γ 0.95, ε 0.9 → 0.1 by 0.001, 1000 episodes). A
preset's figure is, per agent, the mean ± std over seeds of each seed's mean return over its
last 100 episodes, measured once textbook-corrected (the default) and once as printed.
"""

from __future__ import annotations

from dataclasses import dataclass

from rlinf.core.config import TrainConfig
from rlinf.core.history import TAIL_EPISODES, History
from rlinf.core.training import train

STUDY_PRESETS: dict[str, tuple[tuple[str, float], ...]] = {
    "Fig. 3.4": (("q", 1.0), ("soft", 1.0)),
    "Fig. 3.5": (("q", 1.0), ("soft", 10.0)),
}
"""Preset name -> its (algo, β) agents; β is unused by q."""
CLAIMS = {
    "Fig. 3.4": "The study reports soft Q-learning doing worse than Q-learning at β = 1 on "
    "the deterministic cliff (its Fig. 3.4).",
    "Fig. 3.5": "The study reports that with rewards ×10 (β = 10) soft Q-learning behaves "
    "much like Q-learning (its Fig. 3.5).",
}
"""What the study says each preset shows (the Train page puts its runs' measurement beside it)."""
MODES = (False, True)
"""as_printed off (textbook-corrected, the default) and on (the appendix code)."""


@dataclass(frozen=True)
class TailStat:
    """One agent of one preset in one mode: its last-``tail`` returns over seeds."""

    preset: str
    algo: str
    beta: float | None
    """None for q."""
    as_printed: bool
    mean: float
    """Mean over seeds of each seed's mean return over its last ``tail`` episodes."""
    std: float
    """Their standard deviation over seeds (ddof = 0, as the Train page's caption)."""
    seeds: int
    tail: int
    capped: int
    """Episodes cut by the step cap (any episode, not only the tail)."""

    @property
    def label(self) -> str:
        name = "Q-learning" if self.algo == "q" else f"soft Q β={self.beta:g}"
        return f"{name}, {'as printed' if self.as_printed else 'corrected'}"


def preset_beta(name: str) -> float:
    """The β of a preset's soft agent (what its button names)."""
    return next(beta for algo, beta in STUDY_PRESETS[name] if algo == "soft")


def preset_configs(name: str, *, as_printed: bool, seeds: int = 30, seed: int = 0) -> list[TrainConfig]:
    """The configs a preset trains, validated (KeyError for an unknown preset name, ConfigError
    for a seed count out of range)."""
    return [
        TrainConfig(algo=algo, beta=beta, seeds=seeds, seed=seed, as_printed=as_printed).validate()
        for algo, beta in STUDY_PRESETS[name]
    ]


def tail_summary(history: History, *, planned: int, training: bool) -> str:
    """One run's last-100 figure as a preset's caption states it: mean ± std over seeds of each
    seed's mean, and which episodes it averages wherever that is not simply the last 100 of a
    finished run (fewer so far, still training, or a run that stopped before its planned end).
    ValueError before the first episode."""
    tail, n = history.tail_mean(), history.n
    last = "all of them" if n < TAIL_EPISODES else f"episodes {n - TAIL_EPISODES + 1}–{n}"
    if training:
        so_far = f" (only the {n} episodes so far of {planned})" if n < TAIL_EPISODES else f" ({last})"
    elif n < planned:
        so_far = f" (stopped early, after {n} of its {planned} episodes: {last})"
    else:
        so_far = "" if n >= TAIL_EPISODES else f" (all its {n} episodes)"
    return f"{tail.mean():.1f} ± {tail.std(ddof=0):.1f}{so_far}"


def preset_tail_stats(name: str, *, seeds: int = 30, seed: int = 0, tail: int = 100) -> list[TailStat]:
    """Both modes of one preset, agents in preset order, corrected first (trains 4 configs)."""
    stats = []
    for as_printed in MODES:
        for config in preset_configs(name, as_printed=as_printed, seeds=seeds, seed=seed):
            history = train(config, chunk_episodes=config.episodes).history
            per_seed = history.tail_mean(tail)
            stats.append(
                TailStat(
                    preset=name,
                    algo=config.algo,
                    beta=config.beta if config.uses_beta else None,
                    as_printed=as_printed,
                    mean=float(per_seed.mean()),
                    std=float(per_seed.std()),
                    seeds=seeds,
                    tail=tail,
                    capped=int(history.truncated[:, : history.n].sum()),
                )
            )
    return stats
