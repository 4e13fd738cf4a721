"""``rlinf deep train`` as a library call: one learner, one seed block, episode rows and a summary."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rlinf.deep import driver, learners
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


def train(
    *, algo: str, env: str | None, features: str = "onehot", max_steps: int = 100, seeds: int = 4,
    first_seed: int = 0, steps: int = 16_000, beta: float | None = None, gamma: float | None = None,
    autotune: bool = False, actuation_cost: float = 30.0, distance_power: int = 2,
    progress: Callable[[str, int, int], None] | None = None,
) -> tuple[dict[str, np.ndarray], dict]:  # fmt: skip
    """Train ``algo`` on ``env`` for ``seeds`` seeds at once; the episodes table and a summary."""
    env = env or DEFAULT_ENV[algo]
    w = world(env, features=features, max_steps=max_steps, actuation_cost=actuation_cost, distance_power=distance_power)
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
    learner = learners.build(algo, w, learners.config(algo, **overrides))
    seed_list = list(range(first_seed, first_seed + seeds))
    tick = (lambda done, *_: progress(algo, done, learner.iterations) or True) if progress else None
    _, log = driver.train(learner.init, learner.run, seed_list, learner.iterations, chunk=500, on_chunk=tick)
    table = episode_table(
        log, seed_list, run_id=f"deep-{algo}-{first_seed}", env=env, algo=algo, beta=learner.beta,
        gamma=learner.cfg.gamma,
    )  # fmt: skip
    tails = [t for t in (table["return"][table["seed"] == s][-20:] for s in seed_list) if t.size]
    summary = {
        "algo": algo, "env": env, "seeds": seeds, "steps": steps, "episodes": int(len(table["seed"])),
        "mean_return_last_20": float(np.mean([t.mean() for t in tails])) if tails else None,
    }  # fmt: skip
    return table, summary
