"""A tiny counter-free PRNG (xoshiro256+) whose whole state is a uint64[4] array.

The kernels carry this state in and out, so chunked training resumes bit for bit and every
seed has its own stream that depends on the seed value alone.
"""

from __future__ import annotations

import numba as nb
import numpy as np

_GOLDEN = 0x9E3779B97F4A7C15
"""splitmix64's increment (2^64 / φ); also scatters the seed."""
_MIX1, _MIX2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
"""splitmix64's two multipliers."""
_MASK = (1 << 64) - 1


def seed_state(seed: int) -> np.ndarray:
    """Expand an integer seed into xoshiro's state with splitmix64 (never all zero)."""
    x = (int(seed) * _GOLDEN + 0x632BE59BD9B4E019) & _MASK
    words = []
    for _ in range(4):
        x = (x + _GOLDEN) & _MASK
        z = x
        z = ((z ^ (z >> 30)) * _MIX1) & _MASK
        z = ((z ^ (z >> 27)) * _MIX2) & _MASK
        words.append(z ^ (z >> 31))
    return np.array(words, dtype=np.uint64)


@nb.njit(inline="always")
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@nb.njit(inline="always")
def uniform(s):
    """Next double in [0, 1) from state ``s`` (updated in place)."""
    result = s[0] + s[3]
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return np.float64(result >> np.uint64(11)) * (1.0 / 9007199254740992.0)
