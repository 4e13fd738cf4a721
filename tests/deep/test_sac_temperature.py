"""SAC's temperature tuning moves α the way L_α = −log α·(log π + target) says: a fresh policy's
entropy is far above the default target −dim(A) = −2 nats, so α must fall from its start 1/β."""

from __future__ import annotations

import numpy as np

from rlinf.deep import driver, sac
from rlinf.deep.continuous import Config
from rlinf.deep.multigoal_jax import MultiGoal


def test_tuned_alpha_falls_while_the_entropy_is_above_target():
    cfg = Config(steps=1_600, num_envs=8, learning_starts=400, batch_size=64, beta=0.1, autotune=True)
    init, run, _ = sac.make(MultiGoal(), cfg)
    carry, log = driver.train(init, run, [0, 1], cfg.iterations, chunk=cfg.iterations)
    updates = np.asarray(carry.updates)
    assert np.all(updates == cfg.iterations - 400 // 8 + 1)  # one update per vector step from the 400th row on
    entropy = np.nanmean(log.entropy, axis=(1, 2))
    assert np.all(entropy > -2.0)  # the estimate −log π of the actions taken stays above target
    alpha = np.exp(np.asarray(carry.log_alpha))
    # Adam moves log α by about lr = 1e-3 per update in the gradient's direction: 150 updates, ~0.15
    assert np.all(alpha < 10.0 * np.exp(-0.1)), alpha
    assert np.all(alpha > 10.0 * np.exp(-0.3)), alpha
