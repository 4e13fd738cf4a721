"""``rlinf deep train`` as a library call: one learner over its seed blocks, episode rows and a summary."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from rlinf.deep import driver, learners
from rlinf.deep.cells import blocks_of, run_cells
from rlinf.deep.cliff_jax import Cliff
from rlinf.deep.episodes import episode_table
from rlinf.deep.multigoal_jax import MultiGoal

DEFAULT_ENV = {"dqn": "rlinf/MultiGoalDiscrete-v0", "soft-dqn": "rlinf/MultiGoalDiscrete-v0",
               "sac": "rlinf/MultiGoalContinuous-v0", "td3": "rlinf/MultiGoalContinuous-v0"}  # fmt: skip


def world(env: str, *, features: str, max_steps: int, actuation_cost: float, distance_power: int) -> Any:
    if env == "CliffWalking-v1":
        return Cliff(features=features, max_steps=max_steps)
    return MultiGoal(
        discrete=env == "rlinf/MultiGoalDiscrete-v0", actuation_cost=actuation_cost, distance_power=distance_power
    )


@functools.cache
def learner(
    algo: str, env: str, features: str, max_steps: int, actuation_cost: float, distance_power: int,
    overrides: tuple[tuple[str, Any], ...],
) -> learners.Learner:  # fmt: skip
    """Kept per argument tuple, so every seed block of one call shares one compile."""
    w = world(env, features=features, max_steps=max_steps, actuation_cost=actuation_cost, distance_power=distance_power)
    return learners.build(algo, w, learners.config(algo, **dict(overrides)))


def _block(cell: tuple[tuple, list[int]], progress: Callable[[str, int, int], None] | None = None) -> Any:
    """One seed block's logs (numpy, leading axis the block's seeds)."""
    key, seeds = cell
    one = learner(*key)
    label = f"{one.algo} seeds {seeds[0]}-{seeds[-1]}"
    tick = (lambda done, *_: progress(label, done, one.iterations) or True) if progress else None
    return driver.train(one.init, one.run, seeds, one.iterations, chunk=500, on_chunk=tick)[1]


def train(
    *, algo: str, env: str | None, features: str = "onehot", max_steps: int = 100, seeds: int = 4,
    first_seed: int = 0, steps: int = 16_000, beta: float | None = None, gamma: float | None = None,
    autotune: bool = False, actuation_cost: float = 30.0, distance_power: int = 2,
    progress: Callable[[str, int, int], None] | None = None, ray_address: str | None = None,
) -> tuple[dict[str, np.ndarray], dict]:  # fmt: skip
    """Train ``algo`` on ``env`` for ``seeds`` seeds, in blocks of :data:`rlinf.deep.cells.BLOCK_SEEDS`
    (each one vmapped program; two at a time, or Ray tasks at ``ray_address``); the episodes
    table and a summary."""
    env = env or DEFAULT_ENV[algo]
    overrides: dict[str, Any] = {"steps": steps}
    if beta is not None and algo not in learners.SOFT:
        raise ValueError(f"--beta is soft DQN's and SAC's: {algo} has no temperature")
    if beta is not None:
        overrides["beta"] = beta
    if gamma is not None:
        overrides["gamma"] = gamma
    if autotune:
        if algo != "sac":
            raise ValueError("--autotune is SAC's: the other learners have no temperature to tune")
        overrides["autotune"] = True
    key = (algo, env, features, max_steps, actuation_cost, distance_power, tuple(sorted(overrides.items())))
    one = learner(*key)  # builds (and checks the world's actions) before any block starts
    seed_list = list(range(first_seed, first_seed + seeds))
    cells = [(key, block) for block in blocks_of(seed_list)]
    if ray_address is None:
        logs = run_cells(lambda c: _block(c, progress), cells)
    else:
        logs = run_cells(_block, cells, ray_address)
    log = jax.tree.map(lambda *parts: np.concatenate(parts, axis=0), *logs)
    table = episode_table(
        log, seed_list, run_id=f"deep-{algo}-{first_seed}", env=env, algo=algo, beta=one.beta, gamma=one.cfg.gamma,
    )  # fmt: skip
    tails = [t for t in (table["return"][table["seed"] == s][-20:] for s in seed_list) if t.size]
    summary = {
        "algo": algo, "env": env, "seeds": seeds, "steps": steps, "episodes": int(len(table["seed"])),
        "mean_return_last_20": float(np.mean([t.mean() for t in tails])) if tails else None,
    }  # fmt: skip
    return table, summary
