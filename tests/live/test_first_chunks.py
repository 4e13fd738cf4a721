"""A throttled run streams its first second in small chunks (a Start's curve moves at the page's
first refresh), then in the usual half-second chunks, and trains the same episodes either way."""

from __future__ import annotations

import time

import numpy as np

from rlinf.core.algorithms import AgentState
from rlinf.core.blocks import train_blocks
from rlinf.core.config import TrainConfig
from rlinf.core.training import build_mdp, hyper_of
from rlinf.core.warmup import warm_kernels
from rlinf.live import RunManager
from rlinf.live.timing import FIRST_SECOND_CHUNK_SECONDS, THROTTLE_CHUNK_SECONDS

SPEED = 50.0  # the page's default, episodes/s


def test_the_first_second_comes_in_small_chunks_then_the_usual_ones():
    config = TrainConfig(seeds=3, episodes=150)
    warm_kernels()  # as the server's start does: the first chunk does not load the kernel
    manager = RunManager()
    live = manager.start(config, throttle=SPEED)
    seen = [0]  # episodes done, each value once, as a reader polling the run sees them
    while live.snapshot().status == "running":
        if (done := live.snapshot().episodes_done) != seen[-1]:
            seen.append(done)
        time.sleep(0.005)
    steps = np.diff(seen + [live.snapshot().episodes_done])
    small, usual = round(SPEED * FIRST_SECOND_CHUNK_SECONDS), round(SPEED * THROTTLE_CHUNK_SECONDS)
    assert steps[0] == small == 5, seen  # the first chunk: a tenth of a second's worth
    assert usual in steps[1:], seen  # after the first second: half a second's worth
    assert live.snapshot().status == "done"
    mdp = build_mdp(config)  # one chunk of all 150 episodes: the same episodes, bit for bit
    whole = train_blocks(mdp, AgentState.fresh(mdp, config.seed_list), hyper_of(config, mdp), config.episodes)
    np.testing.assert_array_equal(live.snapshot().history.returns[:, : config.episodes], whole.returns)
