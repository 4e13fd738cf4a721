"""The step cap behind the soft β = 1 preset figure: how many episodes of the last-100 window it
cut, the uncapped figure beside it, which way the cap biases, and ``presets --json / --uncapped``.
Window counts and means are recomputed here from the runs' own per-episode records."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rlinf.cli import main
from rlinf.core.config import AS_PRINTED_MAX_STEPS, TrainConfig
from rlinf.core.training import train
from rlinf.study.presets import both_modes_caption, preset_tail_stats, with_uncapped

SEEDS = 2


def window(config: TrainConfig) -> tuple[int, float, float]:
    """(episodes of the last 100 cut at the cap, mean, std over seeds of the per-seed last-100 mean)."""
    h = train(config).history
    cut = int(h.truncated[:, h.n - 100 : h.n].sum())
    per_seed = [float(np.mean(h.returns[s, h.n - 100 : h.n])) for s in range(SEEDS)]
    return cut, float(np.mean(per_seed)), float(np.std(per_seed))


@pytest.fixture(scope="module")
def measured():
    return with_uncapped("Fig. 3.4", seeds=SEEDS)


def test_the_window_count_and_the_uncapped_figure_are_the_runs_own(measured):
    soft = next(s for s in measured if s.algo == "soft" and not s.as_printed and not s.uncapped)
    cut, mean, std = window(TrainConfig(algo="soft", beta=1.0, seeds=SEEDS))
    assert (soft.capped_in_window, soft.mean, soft.std) == (cut, pytest.approx(mean), pytest.approx(std))
    assert cut > 0  # soft Q at β = 1 wanders past 10,000 steps in its last 100 episodes
    free = next(s for s in measured if s.uncapped)
    cut_free, mean_free, std_free = window(
        TrainConfig(algo="soft", beta=1.0, seeds=SEEDS, max_steps=AS_PRINTED_MAX_STEPS)
    )
    assert (free.capped_in_window, free.mean, free.std) == (cut_free, pytest.approx(mean_free), pytest.approx(std_free))
    assert cut_free == 0 and [s.algo for s in measured if s.uncapped] == ["soft"]  # Q-learning is never cut
    text = both_modes_caption("Fig. 3.4", measured)
    assert f"{cut:,} of its {SEEDS * 100:,} last-100 episodes cut at the 10,000-step cap" in text
    assert "so the cap raises the mean" in text
    assert f"uncapped: {mean_free:.1f} ± {std_free:.1f}, the cap adds {mean - mean_free:+.1f}" in text
    assert f"over seeds 0–{SEEDS - 1}" in text


def test_presets_json_lists_every_figure_mode_and_algorithm(capsys):
    assert main(["presets", "--figure", "3.4", "--seeds", str(SEEDS), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["uncapped"] is False and list(out["figures"]) == ["3.4"]
    fig = out["figures"]["3.4"]
    assert set(fig) == {"corrected", "as_printed"} and all(set(m) == {"q", "soft"} for m in fig.values())
    for mode, algos in fig.items():
        for algo, row in algos.items():
            extra = {"beta": 1.0} if algo == "soft" else {}
            cut, mean, std = window(TrainConfig(algo=algo, seeds=SEEDS, as_printed=mode == "as_printed", **extra))
            assert (row["capped_in_window"], row["last100_mean"]) == (cut, pytest.approx(mean))
            assert row["last100_std"] == pytest.approx(std)
    assert fig["corrected"]["soft"]["capped_in_window"] > 0 == fig["as_printed"]["soft"]["capped_in_window"]


def test_presets_uncapped_measures_the_corrected_mode_without_the_cap():
    stats = preset_tail_stats("Fig. 3.5", seeds=SEEDS, uncapped=True)
    corrected = [s for s in stats if not s.as_printed]
    assert all(s.uncapped and s.label.endswith("corrected, uncapped") for s in corrected)
    assert all(s.capped_in_window == 0 for s in stats)
