"""Summaries of learning curves: smoothing, a band across seeds, and thinning for drawing.

Every function works along the last axis, so ``values[n_seeds, n_episodes]`` can be smoothed
per seed in one call. NaN marks an episode a seed has not trained yet: it stays NaN, never
poisons its neighbours, and never raises a warning.
"""

from __future__ import annotations

import numpy as np

BAND_LABELS = {"std": "±1 std", "sem": "±1 standard error", "ci95": "95% CI"}
"""What each band kind is called on a chart."""

# Student-t 0.975 quantiles for 1..30 degrees of freedom (index 0 is df = 1).
_T975 = np.array(
    [
        12.7062,
        4.3027,
        3.1824,
        2.7764,
        2.5706,
        2.4469,
        2.3646,
        2.3060,
        2.2622,
        2.2281,
        2.2010,
        2.1788,
        2.1604,
        2.1448,
        2.1314,
        2.1199,
        2.1098,
        2.1009,
        2.0930,
        2.0860,
        2.0796,
        2.0739,
        2.0687,
        2.0639,
        2.0595,
        2.0555,
        2.0518,
        2.0484,
        2.0452,
        2.0423,
    ]
)
_Z975 = 1.959963984540054

# Keeps weight ** k above ~1e-148 inside an EMA block, so dividing by it cannot overflow.
_EMA_LOG_FLOOR = -340.0
# Once weight ** k is below 2**-55, 1 - weight ** k rounds to 1.0: the EMA needs no debiasing.
_EMA_LOG_SETTLED = -55 * np.log(2.0)


def smooth_ema(y: np.ndarray, weight: float) -> np.ndarray:
    """TensorBoard's debiased exponential moving average along the last axis.

    ``s_t = m_t / (1 - weight**k_t)`` with ``m_t = weight*m_{t-1} + (1-weight)*y_t`` and
    ``k_t`` the number of finite values so far, so the first output equals ``y[0]`` and a
    constant input stays constant. Non-finite entries are skipped and left as they are.
    """
    y = np.asarray(y, dtype=np.float64)
    start = np.zeros(y.shape[:-1])
    return smooth_ema_from(y, weight, start, start.astype(np.int64))[0]


def smooth_ema_from(
    y: np.ndarray, weight: float, m: np.ndarray, count: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``smooth_ema`` of columns that follow ones already smoothed, so a growing curve costs
    only its new columns: ``(smoothed y, m, count)`` where ``m`` (float[...]) and ``count``
    (int[...], the finite values seen) are each row's state after the previous columns and
    come back advanced past ``y``. Start from zeros; equals ``smooth_ema`` of the whole row
    up to rounding (~1e-15 of the values' scale).
    """
    if not 0.0 <= weight < 1.0:
        raise ValueError(f"smoothing weight must be in [0, 1), got {weight}")
    y = np.asarray(y, dtype=np.float64)
    m, count = np.asarray(m, dtype=np.float64), np.asarray(count, dtype=np.int64)
    valid = np.isfinite(y)
    counts = count[..., None] + np.cumsum(valid, axis=-1)
    if y.shape[-1] == 0:
        return y.copy(), m, count
    if weight == 0.0:
        last = y.shape[-1] - 1 - np.argmax(valid[..., ::-1], axis=-1)
        m = np.where(valid.any(axis=-1), np.take_along_axis(y, last[..., None], axis=-1)[..., 0], m)
        return y.copy(), m, counts[..., -1]
    b = np.where(valid, (1.0 - weight) * y, 0.0)
    out = np.empty_like(y)
    # m_t = w**k_t * (carry + sum_j b_j / w**k_j): a cumulative sum, blocked so w**-k stays finite.
    # Powers are looked up (a block adds at most its width to k) and debiasing stops once it is
    # 1.0: the same floats as weight ** k everywhere, without a pow per entry.
    block = max(1, int(_EMA_LOG_FLOOR / np.log(weight)))
    powers = weight ** np.arange(min(block, y.shape[-1]) + 1)
    settled = int(np.ceil(_EMA_LOG_SETTLED / np.log(weight)))
    carry, base = m, count
    for start in range(0, y.shape[-1], block):
        cols = slice(start, start + block)
        k = counts[..., cols]
        decay = powers[k - base[..., None]]
        m = decay * (carry[..., None] + np.cumsum(b[..., cols] / decay, axis=-1))
        debias = np.ones(k.shape)
        early = k < settled
        debias[early] = 1.0 - weight ** k[early]
        out[..., cols] = m / np.where(debias > 0, debias, 1.0)
        carry, base = m[..., -1], k[..., -1]
    return np.where(valid, out, y), carry, base


def moving_average(y: np.ndarray, window: int) -> np.ndarray:
    """Mean of the ``window`` values ending at each index, along the last axis.

    The aligned part equals ``np.convolve(y, np.ones(window) / window, "valid")``; the first
    ``window - 1`` entries, and every window holding a NaN, are NaN. O(n) via cumulative sums.
    """
    y = np.asarray(y, dtype=np.float64)
    start = np.zeros(y.shape[:-1] + (1,))
    return moving_average_from(y, window, start, start.astype(np.int64))[0]


def moving_average_from(
    y: np.ndarray, window: int, sums: np.ndarray, bads: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``moving_average`` of columns that follow ones already averaged: ``(averaged y, sums,
    bads)``. ``sums`` and ``bads`` (float and int ``[..., k]``, 1 <= k <= window) are the last k
    running totals of the finite values and counts of non-finite ones, the first being 0 before
    any column (so start from zeros of shape ``[..., 1]``); they come back advanced past ``y``.
    Carrying the totals rather than raw columns keeps the result bit for bit that of the whole row.
    """
    if int(window) != window or window < 1:
        raise ValueError(f"moving-average window must be a positive integer, got {window}")
    window = int(window)
    y = np.asarray(y, dtype=np.float64)
    bad = ~np.isfinite(y)
    k, n = sums.shape[-1], y.shape[-1]
    sums = np.concatenate(
        [sums[..., :-1], np.cumsum(np.concatenate([sums[..., -1:], np.where(bad, 0.0, y)], -1), -1)], -1
    )
    bads = np.concatenate([bads[..., :-1], np.cumsum(np.concatenate([bads[..., -1:], bad], -1), -1)], -1)
    out = np.full_like(y, np.nan)
    first = max(0, window - k)  # columns before it have no full window yet
    if first < n:
        window_sum = sums[..., k + first :] - sums[..., k + first - window : k + n - window]
        window_bad = bads[..., k + first :] - bads[..., k + first - window : k + n - window]
        out[..., first:] = np.where(window_bad == 0, window_sum / window, np.nan)
    return out, sums[..., -window:], bads[..., -window:]


def band(values: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(mean, lo, hi)`` across seeds (axis 0) of ``values[n_seeds, n]``, ignoring NaN.

    ``std`` is the sample standard deviation (ddof=1), ``sem`` is std / sqrt(n), and ``ci95``
    is mean ± t(0.975, n-1)·sem, with exact t quantiles up to 30 degrees of freedom and the
    Cornish-Fisher expansion beyond (error < 1e-4). A column with one finite seed collapses
    to its mean; a column with none is NaN.
    """
    if kind not in BAND_LABELS:
        raise ValueError(f"unknown band kind {kind!r}: use one of {sorted(BAND_LABELS)}")
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[None, :]
    finite = np.isfinite(values)
    count = finite.sum(axis=0)
    filled = np.where(finite, values, 0.0)
    mean = np.where(count > 0, filled.sum(axis=0) / np.maximum(count, 1), np.nan)
    sq = np.where(finite, (values - mean) ** 2, 0.0).sum(axis=0)
    std = np.where(count > 1, np.sqrt(sq / np.maximum(count - 1, 1)), 0.0)
    if kind == "std":
        half = std
    else:
        half = std / np.sqrt(np.maximum(count, 1))
        if kind == "ci95":
            half = half * _t975(count - 1)
    half = np.where(count > 0, half, np.nan)
    return mean, mean - half, mean + half


def _t975(df: np.ndarray) -> np.ndarray:
    """Student-t 0.975 quantile for integer degrees of freedom (0 maps to 0: no band)."""
    df = np.asarray(df)
    table = _T975[np.clip(df, 1, len(_T975)) - 1]
    d = np.maximum(df, 1).astype(np.float64)
    z = _Z975
    expansion = z + (z**3 + z) / (4 * d) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * d**2)
    return np.where(df < 1, 0.0, np.where(df <= len(_T975), table, expansion))


def downsample(x: np.ndarray, *ys: np.ndarray, max_points: int) -> tuple[np.ndarray, ...]:
    """``(x, *ys)`` thinned along the last axis to at most ``max_points`` points for drawing.

    Keeps every ``step``-th point from the first one, plus the last point. The stride only
    changes when the length crosses a multiple of ``max_points - 1``, so a live curve keeps
    the same points from one refresh to the next. Smooth before thinning, not after.
    """
    if max_points < 1:
        raise ValueError(f"max_points must be at least 1, got {max_points}")
    x = np.asarray(x)
    n = x.shape[-1]
    if n <= max_points:
        return (x, *(np.asarray(y) for y in ys))
    if max_points == 1:
        idx = np.array([n - 1])
    else:
        step = -(-(n - 1) // (max_points - 1))
        idx = np.append(np.arange(0, n - 1, step), n - 1)
    return (x[..., idx], *(np.asarray(y)[..., idx] for y in ys))
