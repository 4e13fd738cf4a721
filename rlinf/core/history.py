"""The per-episode record of a run, filled chunk by chunk into preallocated arrays."""

from __future__ import annotations

import numpy as np

from rlinf.core.algorithms import ChunkResult, Hyper

SEED_FIELDS = ("returns", "lengths", "truncated", "entropy")
"""Arrays with one row per seed and one column per episode."""
EPISODE_FIELDS = ("epsilon", "alpha", "beta", "world_rev")
"""Arrays with one value per episode (the same for every seed)."""
TAIL_EPISODES = 100
"""The study reports a run by the mean return of its last 100 episodes."""


class History:
    """Per (seed, episode) outcomes plus the per-episode parameters that were in force.

    Arrays grow by doubling, so a run can be extended past its planned length.
    """

    def __init__(self, n_seeds: int, capacity: int) -> None:
        capacity = max(1, capacity)
        self.n = 0
        self.returns = np.zeros((n_seeds, capacity))
        self.lengths = np.zeros((n_seeds, capacity), dtype=np.int64)
        self.truncated = np.zeros((n_seeds, capacity), dtype=np.bool_)
        self.entropy = np.zeros((n_seeds, capacity))
        self.epsilon = np.zeros(capacity)
        self.alpha = np.zeros(capacity)
        self.beta = np.zeros(capacity)
        self.world_rev = np.zeros(capacity, dtype=np.int64)

    @property
    def n_seeds(self) -> int:
        return self.returns.shape[0]

    def append(self, chunk: ChunkResult, hyper: Hyper, world_rev: int) -> None:
        """Add one chunk's episodes (the chunk must start where the history ends)."""
        if chunk.episode0 != self.n:
            raise ValueError(f"chunk starts at episode {chunk.episode0}, history at {self.n}")
        stop = self.n + chunk.n_episodes
        self._reserve(stop)
        cols = slice(self.n, stop)
        self.returns[:, cols] = chunk.returns
        self.lengths[:, cols] = chunk.lengths
        self.truncated[:, cols] = chunk.truncated
        self.entropy[:, cols] = chunk.entropy
        self.epsilon[cols] = chunk.epsilon
        self.alpha[cols] = hyper.alpha
        self.beta[cols] = hyper.beta
        self.world_rev[cols] = world_rev
        self.n = stop

    def _reserve(self, size: int) -> None:
        capacity = self.returns.shape[1]
        if size <= capacity:
            return
        new = max(size, 2 * capacity)
        for name in SEED_FIELDS:
            old = getattr(self, name)
            grown = np.zeros((old.shape[0], new), dtype=old.dtype)
            grown[:, :capacity] = old
            setattr(self, name, grown)
        for name in EPISODE_FIELDS:
            old = getattr(self, name)
            grown = np.zeros(new, dtype=old.dtype)
            grown[:capacity] = old
            setattr(self, name, grown)

    @classmethod
    def from_arrays(cls, *, returns, lengths, truncated, entropy, epsilon, alpha, beta, world_rev) -> History:
        """A History of given per-(seed, episode) and per-episode arrays (e.g. read from a store)."""
        history = cls.__new__(cls)
        history.n = int(np.shape(returns)[1])
        history.returns = np.asarray(returns, dtype=np.float64)
        history.lengths = np.asarray(lengths, dtype=np.int64)
        history.truncated = np.asarray(truncated, dtype=np.bool_)
        history.entropy = np.asarray(entropy, dtype=np.float64)
        history.epsilon = np.asarray(epsilon, dtype=np.float64)
        history.alpha = np.asarray(alpha, dtype=np.float64)
        history.beta = np.asarray(beta, dtype=np.float64)
        history.world_rev = np.asarray(world_rev, dtype=np.int64)
        return history

    def view(self, seeds: slice = slice(None)) -> History:
        """The filled part (of some seeds' rows), as views: columns below ``n`` are never written
        again, so readers on other threads may hold it while training goes on."""
        n = self.n
        return History.from_arrays(
            **{name: getattr(self, name)[seeds, :n] for name in SEED_FIELDS},
            **{name: getattr(self, name)[:n] for name in EPISODE_FIELDS},
        )

    def copy(self) -> History:
        """A snapshot holding only the filled part, copied."""
        view = self.view()
        return History.from_arrays(**{name: getattr(view, name).copy() for name in SEED_FIELDS + EPISODE_FIELDS})

    def tail_mean(self, tail: int = TAIL_EPISODES) -> np.ndarray:
        """float64[n_seeds]: each seed's mean return over its last ``tail`` episodes (all of them
        while fewer are done), the study's "last 100" figure; ValueError before the first episode."""
        if self.n == 0:
            raise ValueError("no episode has finished yet")
        return self.returns[:, max(0, self.n - tail) : self.n].mean(axis=1)

    def steps(self) -> np.ndarray:
        """int64[n_seeds, n]: cumulative environment steps at the end of each episode."""
        return np.cumsum(self.lengths[:, : self.n], axis=1)

    def rows(self, seeds: list[int], start: int = 0) -> dict[str, np.ndarray]:
        """Flat columns, seed-major then episode, for episodes ``start`` to the end."""
        n_ep = self.n - start
        if n_ep <= 0:
            return {k: np.zeros(0) for k in ("seed", "episode")}
        cols = slice(start, self.n)
        tile = lambda a: np.tile(a[cols], self.n_seeds)
        return {
            "seed": np.repeat(np.asarray(seeds, dtype=np.int64), n_ep),
            "episode": tile(np.arange(self.returns.shape[1])),
            "return": self.returns[:, cols].ravel(),
            "length": self.lengths[:, cols].ravel(),
            "truncated": self.truncated[:, cols].ravel().astype(np.int64),
            "epsilon": tile(self.epsilon),
            "beta": tile(self.beta),
            "alpha": tile(self.alpha),
            "entropy": self.entropy[:, cols].ravel(),
            "world_rev": tile(self.world_rev),
        }
