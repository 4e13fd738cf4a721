"""The page studies' trainings stop part-way once their cancel flag is set from another thread
(as ui.jobs sets it when a session ends): Cancelled, raised from inside the kernel's loop, not
after the training finished."""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest

from rlinf.core.cancel import Cancelled
from rlinf.core.config import TrainConfig
from rlinf.study.finetune import pretrain_finetune
from rlinf.study.goals import goals_experiment
from rlinf.study.multigoal import MAX_SIZE, MultiGoalConfig, policy_outcomes, pretrain, variant_mdp
from rlinf.study.robustness import RobustConfig, robustness

BIG = MultiGoalConfig(seeds=1000, pretrain_episodes=20_000)
"""Minutes of training: finishing before the flag is set would fail the test."""


def cancelled_soon(job, delay: float = 0.3) -> np.ndarray:
    """Run ``job(cancel)`` with the flag set ``delay`` seconds in; the flag, for checks."""
    cancel = np.zeros(1, dtype=np.uint8)
    timer = threading.Timer(delay, cancel.__setitem__, (0, 1))
    timer.start()
    try:
        with pytest.raises(Cancelled):
            job(cancel)
    finally:
        timer.cancel()
    return cancel


def test_the_multigoal_training_stops_inside_a_chunk() -> None:
    cancelled_soon(lambda cancel: goals_experiment(BIG, cancel=cancel))


def test_pretraining_stops_inside_a_chunk() -> None:
    # the largest world: its long episodes make a 1,000,000-episode chunk take seconds (4.5 s on an
    # idle core here); on the default 9 × 9 grid it was over in 0.6 s, before a fast CPU saw the flag
    one = replace(BIG, seeds=1, pretrain_episodes=1_000_000, size=MAX_SIZE)
    cancelled_soon(lambda cancel: pretrain(one, chunk=1_000_000, cancel=cancel))


def test_fine_tuning_stops_part_way() -> None:
    config = MultiGoalConfig(seeds=2, pretrain_episodes=5, finetune_episodes=200_000)
    pre = pretrain(config)
    cancelled_soon(lambda cancel: pretrain_finetune(config, pre, cancel=cancel))


def test_the_robustness_study_stops_inside_a_training() -> None:
    config = RobustConfig(betas=(1.0,), seeds=10, replicates=1, train=TrainConfig(episodes=200_000))
    cancelled_soon(lambda cancel: robustness(config, cancel=cancel))


def test_a_flag_left_clear_changes_nothing() -> None:
    config = MultiGoalConfig(seeds=2, pretrain_episodes=20, n_rollouts=50)
    plain = goals_experiment(config)
    flagged = goals_experiment(config, cancel=np.zeros(1, dtype=np.uint8))
    assert np.array_equal(plain.seed_table()["goal_entropy"], flagged.seed_table()["goal_entropy"])
    for agent in ("hard", "soft"):
        assert np.array_equal(plain.pretrained.states[agent].q, flagged.pretrained.states[agent].q)


def test_an_exact_evaluation_stops_inside_its_pass() -> None:
    """A pass that would push a never-ending policy's distribution for 10⁹ steps (about an hour):
    the flag set 0.3 s in stops it, where before only the next training could notice."""
    world = variant_mdp("north", 21)
    start = int(np.flatnonzero(world.start)[0])
    pi = np.zeros((1, world.n_states, 4))
    pi[0, :, 1] = 1.0
    pi[0, start + 1] = (0.0, 0.0, 0.0, 1.0)  # right from the start, then left back: never at a goal
    assert policy_outcomes(world, pi, 1000)[2][0, -1] == 1.0  # still going at any cap
    cancelled_soon(lambda cancel: policy_outcomes(world, pi, 10**9, cancel=cancel))
