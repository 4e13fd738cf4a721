"""A β sweep holds only what it draws and takes a bounded grid (rlinf.study.sweep)."""

from __future__ import annotations

import numpy as np
import pytest

from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.training import train
from rlinf.study.sweep import MAX_BETAS, SweepCancelled, beta_sweep, train_final

TINY = {"seeds": 3, "episodes": 120, "max_steps": 300}


def test_a_training_kept_as_its_tail_gives_the_numbers_of_the_whole_history() -> None:
    config = TrainConfig(algo="soft", beta=2.0, **TINY)
    final, truncated, capped = train_final(config, tail=30)
    history = train(config).history
    for metric, field in (("return", "returns"), ("length", "lengths"), ("entropy", "entropy")):
        np.testing.assert_array_equal(final[metric], getattr(history, field)[:, -30:].astype(np.float64).mean(axis=1))
    np.testing.assert_array_equal(truncated, history.truncated[:, -30:].mean(axis=1))
    assert capped == int(history.truncated.sum()) > 0


def test_the_grid_is_capped_before_anything_trains() -> None:
    with pytest.raises(ConfigError, match=f"at most {MAX_BETAS} betas, got {MAX_BETAS + 1}"):
        beta_sweep("CliffWalking-v1", [1.0 + i for i in range(MAX_BETAS + 1)], **TINY)


def test_the_page_refuses_more_betas_than_the_ceiling_in_one_line(open_page) -> None:
    at = open_page("pages/beta_sweep.py")
    at.text_input(key="sweep-betas").set_value(",".join(str(1 + i) for i in range(MAX_BETAS + 1))).run()
    assert [e.value for e in at.error] == [f"a sweep takes at most {MAX_BETAS} βs, got {MAX_BETAS + 1}"]
    assert at.button(key="sweep-run").disabled
    assert f"at most {MAX_BETAS} βs" in at.text_input(key="sweep-betas").help


def test_a_set_cancel_flag_stops_the_sweep() -> None:
    cancel = np.ones(1, dtype=np.uint8)
    with pytest.raises(SweepCancelled):
        beta_sweep("CliffWalking-v1", [1.0], cancel=cancel, **TINY)
