"""Learning-curve summaries: checked against their textbook definitions, NaN-aware, silent."""

import math
import warnings

import numpy as np
import pytest

from rlinf.core.stats import (
    BAND_LABELS,
    band,
    downsample,
    moving_average,
    moving_average_from,
    smooth_ema,
    smooth_ema_from,
)


def _tensorboard_ema(y, weight):
    """TensorBoard's loop, verbatim in Python: the reference the vectorised version must match."""
    last, k, out = 0.0, 0, []
    for v in y:
        if not np.isfinite(v):
            out.append(v)
            continue
        last = last * weight + (1 - weight) * v
        k += 1
        out.append(last / (1 - weight**k))
    return np.array(out)


def _t_cdf(q, df):
    """Student-t CDF by numerical integration (no scipy here)."""
    t = np.linspace(0.0, q, 100_001)
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)
    return 0.5 + np.trapezoid(c * (1 + t * t / df) ** (-(df + 1) / 2), t)


@pytest.fixture(autouse=True)
def _no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


@pytest.mark.parametrize("weight", [0.01, 0.5, 0.9, 0.99, 0.999])
def test_ema_matches_tensorboard_loop_and_keeps_nan(weight):
    y = np.random.default_rng(0).normal(size=3000) * 10
    y[:5] = np.nan
    y[400:450] = np.nan
    got = smooth_ema(y, weight)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(y))
    np.testing.assert_allclose(got, _tensorboard_ema(y, weight), rtol=1e-9, atol=1e-9)


def test_ema_is_debiased():
    y = np.array([5.0, 1.0, 2.0, 3.0])
    assert smooth_ema(y, 0.9)[0] == pytest.approx(5.0, rel=1e-12)
    np.testing.assert_allclose(smooth_ema(np.full(2000, -13.0), 0.95), -13.0)


def test_ema_works_per_row_and_weight_zero_is_identity():
    y = np.random.default_rng(1).normal(size=(3, 200))
    y[1, :20] = np.nan
    got = smooth_ema(y, 0.8)
    for row, out in zip(y, got):
        np.testing.assert_allclose(out, _tensorboard_ema(row, 0.8), atol=1e-12)
    np.testing.assert_array_equal(smooth_ema(y, 0.0), y)


def test_ema_rejects_weight_one():
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        smooth_ema(np.ones(3), 1.0)


@pytest.mark.parametrize("window", [1, 2, 10, 100])
def test_moving_average_is_aligned_convolve(window):
    y = np.random.default_rng(2).normal(size=500)
    got = moving_average(y, window)
    assert np.isnan(got[: window - 1]).all()
    expected = np.convolve(y, np.ones(window) / window, "valid")
    np.testing.assert_allclose(got[window - 1 :], expected, atol=1e-10)


def test_moving_average_nan_only_spoils_its_own_windows():
    y = np.arange(20, dtype=float)
    y[10] = np.nan
    got = moving_average(y, 3)
    assert np.isnan(got[10:13]).all()
    assert got[9] == 8.0 and got[13] == 12.0
    assert np.isnan(moving_average(np.ones(4), 5)).all()
    np.testing.assert_allclose(moving_average(np.ones((2, 6)), 3)[:, 2:], 1.0)


def _gappy_rows() -> np.ndarray:
    y = np.random.default_rng(4).normal(-13.0, 10.0, size=(4, 5000))
    y[np.random.default_rng(5).random(y.shape) < 0.02] = np.nan
    y[1, :300] = np.nan
    y[2, 10], y[3, 4999] = np.inf, -np.inf
    return y


SPLITS = [0, 1, 7, 8, 500, 3000, 3001]
"""Where a growing curve is continued: an empty first part, single columns, long parts."""


@pytest.mark.parametrize("weight", [0.0, 0.5, 0.9, 0.999])
def test_ema_continued_part_by_part_equals_the_whole_row(weight):
    y = _gappy_rows()
    m, count, parts = np.zeros(4), np.zeros(4, dtype=np.int64), []
    for part in np.array_split(y, SPLITS, axis=1):
        out, m, count = smooth_ema_from(part, weight, m, count)
        parts.append(out)
    got, whole = np.concatenate(parts, axis=1), smooth_ema(y, weight)
    np.testing.assert_array_equal(got[~np.isfinite(y)], y[~np.isfinite(y)])  # skipped, left as they are
    np.testing.assert_allclose(got, whole, rtol=1e-12, atol=1e-12 * np.nanmax(np.abs(whole[np.isfinite(whole)])))
    np.testing.assert_array_equal(count, np.isfinite(y).sum(axis=1))


@pytest.mark.parametrize("window", [1, 3, 50, 6000])
def test_moving_average_continued_part_by_part_is_the_whole_row_bit_for_bit(window):
    y = _gappy_rows()
    sums, bads, parts = np.zeros((4, 1)), np.zeros((4, 1), dtype=np.int64), []
    for part in np.array_split(y, SPLITS, axis=1):
        out, sums, bads = moving_average_from(part, window, sums, bads)
        parts.append(out)
        assert sums.shape[1] <= window
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), moving_average(y, window))


def test_band_std_and_sem():
    rng = np.random.default_rng(3)
    values = rng.normal(size=(10, 50))
    mean, lo, hi = band(values, "std")
    np.testing.assert_allclose(mean, values.mean(axis=0))
    np.testing.assert_allclose(hi - mean, values.std(axis=0, ddof=1))
    np.testing.assert_allclose(mean - lo, hi - mean)
    _, lo_sem, hi_sem = band(values, "sem")
    np.testing.assert_allclose((hi_sem - lo_sem) * np.sqrt(10), hi - lo)


@pytest.mark.parametrize("n_seeds", [2, 3, 5, 10, 31, 32, 60])
def test_ci95_uses_the_student_t_quantile(n_seeds):
    values = np.random.default_rng(4).normal(size=(n_seeds, 7))
    mean, lo_sem, hi_sem = band(values, "sem")
    _, lo, hi = band(values, "ci95")
    t = (hi - mean) / (hi_sem - mean)
    np.testing.assert_allclose(t, t[0])
    assert t[0] > 1.96
    assert abs(_t_cdf(t[0], n_seeds - 1) - 0.975) < 2e-4


def test_band_collapses_with_one_seed_and_handles_nan_columns():
    one = np.array([[1.0, 2.0, 3.0]])
    for kind in BAND_LABELS:
        mean, lo, hi = band(one, kind)
        np.testing.assert_array_equal(lo, mean)
        np.testing.assert_array_equal(hi, mean)
    values = np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan]])
    mean, lo, hi = band(values, "ci95")
    assert mean[0] == 2.0 and lo[0] < 2.0 < hi[0]
    assert mean[1] == lo[1] == hi[1] == 2.0
    assert np.isnan([mean[2], lo[2], hi[2]]).all()


def test_band_rejects_unknown_kind():
    with pytest.raises(ValueError, match="ci95"):
        band(np.ones((2, 2)), "iqr")


@pytest.mark.parametrize("n", [1, 99, 100, 101, 1000, 12345])
def test_downsample_bounds_size_and_keeps_ends(n):
    x = np.arange(n)
    y = np.vstack([x * 2, x * 3])
    xs, ys = downsample(x, y, max_points=100)
    assert len(xs) <= 100 and ys.shape == (2, len(xs))
    assert xs[0] == 0 and xs[-1] == n - 1
    np.testing.assert_array_equal(ys[1], xs * 3)
    assert np.all(np.diff(xs) > 0)


def test_downsample_keeps_its_points_as_a_live_curve_grows():
    (a,) = downsample(np.arange(1500), max_points=100)
    (b,) = downsample(np.arange(1520), max_points=100)
    np.testing.assert_array_equal(a[:-1], b[: len(a) - 1])
