"""The study's Fig. 3.4 and Fig. 3.5 as presets, and their last-100 returns in both modes.

Each preset is Q-learning beside soft Q-learning at one β on CliffWalking-v1 with the study's
settings (TrainConfig's defaults: α 0.8, γ 0.95, ε 0.9 → 0.1 by 0.001, 1000 episodes). A
preset's figure is, per agent, the mean ± std over seeds of each seed's mean return over its
last 100 episodes, measured once textbook-corrected (the default) and once as printed.

The corrected mode cuts an episode at 10,000 steps; as printed nothing is cut. At β = 1 soft Q
wanders, so some episodes of the last-100 window are cut: each cut episode is one of the longest,
most negative ones, stopped early, so the cap raises the window's mean (it flatters the corrected
figure). ``capped_in_window`` counts them, and ``uncapped=True`` measures the corrected mode with
the as-printed safety cap instead (10,000,000 steps, which no run here reaches).
"""

from __future__ import annotations

from dataclasses import dataclass

from rlinf.core.config import AS_PRINTED_MAX_STEPS, DEFAULT_MAX_STEPS, TrainConfig
from rlinf.core.history import TAIL_EPISODES, History
from rlinf.core.numbers import fmt
from rlinf.core.progress import Progress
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
    capped_in_window: int = 0
    """Episodes of the last-``tail`` window cut by the step cap, over all seeds."""
    uncapped: bool = False
    """Measured without the corrected mode's cap (the as-printed safety cap instead)."""

    @property
    def label(self) -> str:
        name = "Q-learning" if self.algo == "q" else f"soft Q β={self.beta:g}"
        mode = "as printed" if self.as_printed else "corrected, uncapped" if self.uncapped else "corrected"
        return f"{name}, {mode}"

    def as_dict(self) -> dict:
        """``presets --json``'s entry of one (figure, mode, algorithm)."""
        return {
            "beta": self.beta,
            "last100_mean": self.mean,
            "last100_std": self.std,
            "capped_in_window": self.capped_in_window,
            "capped": self.capped,
            "seeds": self.seeds,
            "uncapped": self.uncapped or self.as_printed,
        }


def preset_beta(name: str) -> float:
    """The β of a preset's soft agent (what its button names)."""
    return next(beta for algo, beta in STUDY_PRESETS[name] if algo == "soft")


def preset_configs(
    name: str, *, as_printed: bool, seeds: int = 30, seed: int = 0, uncapped: bool = False
) -> list[TrainConfig]:
    """The configs a preset trains, validated (KeyError for an unknown preset name, ConfigError
    for a seed count out of range); ``uncapped``: the corrected mode with the as-printed safety cap
    instead of its 10,000 steps."""
    cap = AS_PRINTED_MAX_STEPS if uncapped and not as_printed else None
    return [
        TrainConfig(algo=algo, beta=beta, seeds=seeds, seed=seed, as_printed=as_printed, max_steps=cap).validate()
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
    return f"{fmt(tail.mean())} ± {fmt(tail.std(ddof=0))}{so_far}"


def preset_tail_stats(
    name: str, *, seeds: int = 30, seed: int = 0, tail: int = 100, uncapped: bool = False
) -> list[TailStat]:
    """Both modes of one preset, agents in preset order, corrected first (trains 4 configs)."""
    return [
        tail_stat(name, config, tail, uncapped=uncapped)
        for as_printed in MODES
        for config in preset_configs(name, as_printed=as_printed, seeds=seeds, seed=seed, uncapped=uncapped)
    ]


def tail_stat(name: str, config: TrainConfig, tail: int = 100, *, uncapped: bool = False) -> TailStat:
    """Train ``config`` and measure its last-``tail`` window, and how many of its episodes were cut."""
    history = train(config, chunk_episodes=config.episodes).history
    window = slice(max(0, history.n - tail), history.n)
    per_seed = history.tail_mean(tail)
    return TailStat(
        preset=name,
        algo=config.algo,
        beta=config.beta if config.uses_beta else None,
        as_printed=config.as_printed,
        mean=float(per_seed.mean()),
        std=float(per_seed.std()),
        seeds=config.seeds,
        tail=tail,
        capped=int(history.truncated[:, : history.n].sum()),
        capped_in_window=int(history.truncated[:, window].sum()),
        uncapped=uncapped and not config.as_printed,
    )


def with_uncapped(name: str, *, seeds: int = 30, seed: int = 0, on_progress: Progress | None = None) -> list[TailStat]:
    """Both modes, plus the corrected mode measured without its cap for every agent whose window the
    cap cut (the Train page's "both modes": the capped figure with the uncapped one beside it).
    ``on_progress(done, total)`` after each training (the total grows by the uncapped ones)."""
    configs = [c for as_printed in MODES for c in preset_configs(name, as_printed=as_printed, seeds=seeds, seed=seed)]
    stats = []
    for config in configs:
        stats.append(tail_stat(name, config, 100))
        if on_progress is not None:
            on_progress(len(stats), len(configs))
    cut = [s for s in stats if s.capped_in_window and not s.as_printed]
    for i, s in enumerate(cut):
        config = next(
            c for c in preset_configs(name, as_printed=False, seeds=seeds, seed=seed, uncapped=True) if c.algo == s.algo
        )
        stats.append(tail_stat(name, config, s.tail, uncapped=True))
        if on_progress is not None:
            on_progress(len(configs) + i + 1, len(configs) + len(cut))
    return stats


def cap_note(stat: TailStat, uncapped: TailStat | None) -> str:
    """What the step cap did to one corrected figure: episodes of its window cut, the uncapped figure,
    and which way the cap biases it; empty when nothing in the window was cut."""
    if not stat.capped_in_window or stat.as_printed or stat.uncapped:
        return ""
    episodes = stat.seeds * stat.tail
    text = (
        f" ({stat.capped_in_window:,} of its {episodes:,} last-{stat.tail} episodes cut at the "
        f"{DEFAULT_MAX_STEPS:,}-step cap; a cut episode is one of the longest, worst ones stopped early, "
        "so the cap raises the mean"
    )
    if uncapped is None:
        return text + ")"
    return (
        text + f"; uncapped: {uncapped.mean:.1f} ± {uncapped.std:.1f}, the cap adds {stat.mean - uncapped.mean:+.1f})"
    )


def both_modes_caption(name: str, stats: list[TailStat], first_seed: int = 0) -> str:
    """The Train page's "both modes" caption: every agent in both modes, each capped corrected figure
    with its cut episodes, its uncapped figure beside it and the cap's direction (:func:`with_uncapped`)."""
    last = first_seed + stats[0].seeds - 1
    uncapped = {s.algo: s for s in stats if s.uncapped}
    parts = [
        f"{t.label}: {fmt(t.mean)} ± {fmt(t.std)}" + cap_note(t, uncapped.get(t.algo)) for t in stats if not t.uncapped
    ]
    return (
        f"{name} over seeds {first_seed}–{last}, mean ± std over seeds of the last-100 mean return, "
        "textbook-corrected (random tie-breaking, V(goal) = 0, 10,000-step cap) and as printed (the appendix "
        "code: first-index argmax, no terminal masking, no cap): " + "; ".join(parts) + "."
    )
