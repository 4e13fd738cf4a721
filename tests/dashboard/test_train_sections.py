"""The Train page is a page of sections (ui/train), its logic in the library: app.py composes,
the sections lay out, and the facts they state come from one place each."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from rlinf.core.config import ConfigError, TrainConfig, configs_for
from rlinf.core.history import History
from rlinf.core.training import train
from rlinf.store.catalog import tail_return
from rlinf.study.presets import preset_configs, tail_summary

ROOT = Path(__file__).resolve().parents[2]
SECTIONS = sorted((ROOT / "ui" / "train").glob("*.py"))


def imported(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module.split(".")[0])
    return found


def test_app_py_composes_sections_and_holds_no_numpy():
    assert len((ROOT / "app.py").read_text().splitlines()) <= 150
    assert len(SECTIONS) >= 8
    for path in [ROOT / "app.py", *SECTIONS]:
        assert "numpy" not in imported(path), path.name


def history_of(returns: list[list[float]]) -> History:
    r = np.asarray(returns, dtype=np.float64)
    zeros = np.zeros(r.shape[1])
    return History.from_arrays(
        returns=r,
        lengths=np.ones(r.shape, dtype=np.int64),
        truncated=np.zeros(r.shape, dtype=bool),
        entropy=np.zeros(r.shape),
        epsilon=zeros,
        alpha=zeros,
        beta=zeros,
        world_rev=zeros.astype(np.int64),
    )


def test_the_tail_mean_is_each_seeds_mean_of_its_last_episodes():
    h = history_of([list(range(150)), [1.0] * 150])
    np.testing.assert_array_equal(h.tail_mean(), [np.mean(range(50, 150)), 1.0])
    np.testing.assert_array_equal(h.tail_mean(10), [np.mean(range(140, 150)), 1.0])
    short = history_of([[1.0, 3.0]])
    np.testing.assert_array_equal(short.tail_mean(), [2.0])  # fewer than 100: all of them
    assert tail_return(h) == pytest.approx((np.mean(range(50, 150)) + 1.0) / 2)  # `runs show`
    with pytest.raises(ValueError):
        history_of([[]]).tail_mean()


def test_a_preset_summary_says_which_episodes_it_averages():
    h = history_of([[-10.0] * 120, [-20.0] * 120])
    assert tail_summary(h, planned=1000, training=True) == "-15.0 ± 5.0 (episodes 21–120)"
    assert tail_summary(h, planned=120, training=False) == "-15.0 ± 5.0"
    assert tail_summary(h, planned=1000, training=False) == (
        "-15.0 ± 5.0 (stopped early, after 120 of its 1000 episodes: episodes 21–120)"
    )
    assert tail_summary(history_of([[-1.0] * 7]), planned=1000, training=True) == (
        "-1.0 ± 0.0 (only the 7 episodes so far of 1000)"
    )


def test_the_study_presets_train_what_the_page_and_cli_use():
    configs = preset_configs("Fig. 3.5", as_printed=False, seeds=3)
    assert [(c.algo, c.beta, c.seeds, c.env) for c in configs] == [
        ("q", 1.0, 3, "CliffWalking-v1"),
        ("soft", 10.0, 3, "CliffWalking-v1"),
    ]
    with pytest.raises(ConfigError, match="seeds must be in 1..1,000, got 0"):
        preset_configs("Fig. 3.4", as_printed=False, seeds=0)
    run = train(configs[0].with_(episodes=30), chunk_episodes=30)
    assert run.history.tail_mean().shape == (3,)


def test_configs_for_one_run_per_hard_algo_and_per_soft_beta():
    configs = configs_for(["q", "soft"], "1, 10", dict(seeds=2.0, episodes=50.0))
    assert [(c.algo, c.beta, c.seeds, c.episodes) for c in configs] == [
        ("q", 1.0, 2, 50),
        ("soft", 1.0, 2, 50),
        ("soft", 10.0, 2, 50),
    ]
    assert all(isinstance(c.seeds, int) for c in configs)
    with pytest.raises(ConfigError, match="seeds must be a whole number in 1..1,000, got 2.5"):
        configs_for(["q"], "1", dict(seeds=2.5))
    assert configs_for(["q"], "not read for q", dict(seeds=1.0))[0] == TrainConfig(seeds=1).validate()
