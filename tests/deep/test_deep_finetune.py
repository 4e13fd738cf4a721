"""Fig. 4.2 deep: when a run has reached and held its threshold, and the fine-tuning world's one goal."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from rlinf.deep.finetune import first_held
from rlinf.deep.multigoal_jax import MultiGoal


def test_first_held_needs_hold_evaluations_in_a_row():
    shares = np.array(
        [
            [0.9, 0.1, 0.85, 0.8, 0.9],  # first pair in a row from index 2
            [0.2, 0.3, 0.5, 0.79, 0.95],  # never twice in a row
            [0.8, 0.8, 0.0, 0.0, 0.0],  # at once (the threshold is inclusive)
        ]
    )
    assert first_held(shares, threshold=0.8, hold=2).tolist() == [2, -1, 0]
    assert first_held(shares, threshold=0.8, hold=1).tolist() == [0, 4, 0]


def test_only_goal_makes_the_other_goals_floor():
    world = MultiGoal(discrete=True, only_goal=0)
    north = world.at(jnp.array([0.0, 4.5]))
    _, out = world.step(north, jnp.int32(3))  # up, onto the north goal: not a goal any more
    assert not bool(out.terminated) and int(out.goal) == -1
    d_east = float(np.hypot(5.0, 5.5))
    assert float(out.reward) == np.float32(-30.0 - d_east**2)
    _, out = world.step(world.at(jnp.array([3.5, 0.0])), jnp.int32(1))  # east onto (4.5, 0)
    assert bool(out.terminated) and int(out.goal) == 0
    assert float(out.reward) == np.float32(-30.0 - 0.25 + 10.0)
