"""The per-episode record of a run, filled chunk by chunk into preallocated arrays."""

from __future__ import annotations

import numpy as np

from rlinf.algorithms import ChunkResult, Hyper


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
        for name in ("returns", "lengths", "truncated", "entropy"):
            old = getattr(self, name)
            grown = np.zeros((old.shape[0], new), dtype=old.dtype)
            grown[:, :capacity] = old
            setattr(self, name, grown)
        for name in ("epsilon", "alpha", "beta", "world_rev"):
            old = getattr(self, name)
            grown = np.zeros(new, dtype=old.dtype)
            grown[:capacity] = old
            setattr(self, name, grown)

    def copy(self) -> "History":
        """A snapshot holding only the filled part (for readers on other threads)."""
        other = History.__new__(History)
        other.n = self.n
        for name in ("returns", "lengths", "truncated", "entropy"):
            setattr(other, name, getattr(self, name)[:, : self.n].copy())
        for name in ("epsilon", "alpha", "beta", "world_rev"):
            setattr(other, name, getattr(self, name)[: self.n].copy())
        return other

    def steps(self) -> np.ndarray:
        """int64[n_seeds, n]: cumulative environment steps at the end of each episode."""
        return np.cumsum(self.lengths[:, : self.n], axis=1)

    def rows(self, seeds: list[int], start: int = 0) -> dict[str, np.ndarray]:
        """Flat columns, seed-major then episode, for episodes ``start`` to the end."""
        n_ep = self.n - start
        if n_ep <= 0:
            return {k: np.zeros(0) for k in ("seed", "episode")}
        cols = slice(start, self.n)
        tile = lambda a: np.tile(a[cols], self.n_seeds)  # noqa: E731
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
