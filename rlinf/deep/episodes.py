"""A vmapped run's per-step log as episode rows: the tabular episodes CSV's columns where they mean
the same (rlinf.core.columns.EPISODE_COLUMNS), plus ``step``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rlinf.core.columns import EPISODE_COLUMNS

DEEP_EPISODE_COLUMNS = (*EPISODE_COLUMNS, "step")
"""``step``: the seed's env steps (over all its envs) when the episode ended. ``epsilon`` is ε at
the episode's last step (empty for SAC and TD3, which do not explore by ε); ``alpha`` is empty (the
tabular TD step size has no deep counterpart; the Adam step size is a config, not a column);
``entropy`` is the mean over the episode's steps of the policy's entropy (nats) at the state acted
in (SAC: −log π of the action taken, a one-sample estimate; DQN and TD3: 0 and empty)."""


def episode_table(
    log, seeds: Sequence[int], *, run_id: str, env: str, algo: str, beta: float | None, gamma: float
) -> dict[str, np.ndarray]:
    """Rows of every episode that ended, seed by seed, in the order they ended (ties: env order).
    ``log`` holds arrays [seed, iteration, env] with reward, done, terminated, epsilon, entropy."""
    parts = [_one_seed(log, i, seed) for i, seed in enumerate(seeds)]
    rows = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}
    n = len(rows.get("seed", ()))
    return {
        "run_id": np.full(n, run_id, dtype=object),
        "env": np.full(n, env, dtype=object),
        "algo": np.full(n, algo, dtype=object),
        "seed": rows.get("seed", np.zeros(0, np.int64)),
        "episode": rows.get("episode", np.zeros(0, np.int64)),
        "return": rows.get("return", np.zeros(0)),
        "length": rows.get("length", np.zeros(0, np.int64)),
        "truncated": rows.get("truncated", np.zeros(0, np.int64)),
        "epsilon": rows.get("epsilon", np.zeros(0)),
        "beta": np.full(n, np.nan if beta is None else float(beta)),
        "alpha": np.full(n, np.nan),
        "gamma": np.full(n, float(gamma)),
        "entropy": rows.get("entropy", np.zeros(0)),
        "world_rev": np.zeros(n, np.int64),
        "step": rows.get("step", np.zeros(0, np.int64)),
    }


def _one_seed(log, index: int, seed: int) -> dict[str, np.ndarray]:
    reward = np.asarray(log.reward[index], np.float64)  # [iterations, envs]
    done = np.asarray(log.done[index], bool)
    terminated = np.asarray(log.terminated[index], bool)
    epsilon = np.broadcast_to(np.asarray(log.epsilon[index], np.float64), reward.shape)
    entropy = np.asarray(log.entropy[index], np.float64)
    iterations, envs = reward.shape
    returns, lengths, truncs, eps, ents, ends_at = [], [], [], [], [], []
    for e in range(envs):
        ends = np.flatnonzero(done[:, e])
        starts = np.concatenate([[0], ends[:-1] + 1])
        stop = ends[-1] + 1 if ends.size else 0  # reduceat's last sum would run on into the unfinished episode

        def per_episode(x: np.ndarray, starts=starts, stop=stop) -> np.ndarray:
            return np.add.reduceat(x[:stop], starts) if stop else np.zeros(0)

        sums = per_episode(reward[:, e])
        ent_sums = per_episode(np.nan_to_num(entropy[:, e], nan=0.0))
        ent_nan = per_episode(np.isnan(entropy[:, e]).astype(np.int64))
        length = ends - starts + 1
        returns.append(sums)
        lengths.append(length)
        truncs.append(~terminated[ends, e])
        eps.append(epsilon[ends, e])
        ents.append(np.where(ent_nan == length, np.nan, ent_sums / np.maximum(length - ent_nan, 1)))
        ends_at.append(ends * envs + e)
    order = np.argsort(np.concatenate(ends_at), kind="stable")
    cat = lambda parts: np.concatenate(parts)[order]
    end_index = cat(ends_at)
    return {
        "seed": np.full(order.size, seed, np.int64),
        "episode": np.arange(order.size, dtype=np.int64),
        "return": cat(returns),
        "length": cat(lengths).astype(np.int64),
        "truncated": cat(truncs).astype(np.int64),
        "epsilon": cat(eps),
        "entropy": cat(ents),
        "step": ((end_index // envs) + 1) * envs,
    }
