"""The curve cache: a keyed curve, extended as its run grows, draws the numbers a fresh one draws.

Histories are real ``History`` objects grown chunk by chunk (read through ``view()`` snapshots as
the dashboard reads a training run), with NaN and inf entries and a few all-NaN episodes.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import threading
import uuid

import numpy as np
import pytest

from rlinf.core.algorithms import ChunkResult, Hyper
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.viz import figures
from rlinf.viz.curve_cache import CurveCache, Spec

HYPER = Hyper(algo="q", alpha=0.5, gamma=0.99, beta=1.0, eps_start=1.0, eps_end=0.05, eps_decay=0.01, max_steps=200)
GROWTH = [1, 6, 30, 2, 90, 1, 250, 40, 600]
"""Chunk sizes: single episodes, chunks shorter and longer than the window, and past max_points."""
SPEC = Spec(field="returns", x_axis="steps", smoothing="ema", param=0.9, band="ci95")
FRESH = figures.CurveOptions(x_axis="steps", smoothing="ema", ema_weight=0.9, band="ci95")
"""One curve as the cache names it and as the figures name it."""


def chunk(rng: np.random.Generator, episode0: int, n_seeds: int, n: int) -> ChunkResult:
    returns = rng.normal(-13.0, 6.0, size=(n_seeds, n))
    returns[rng.random(returns.shape) < 0.03] = np.nan
    returns[rng.random(returns.shape) < 0.005] = -np.inf
    entropy = rng.gamma(2.0, 0.3, size=(n_seeds, n))
    entropy[rng.random(entropy.shape) < 0.03] = np.nan
    if n > 3:  # an episode no seed has a value for
        returns[:, 2] = entropy[:, 2] = np.nan
    return ChunkResult(
        episode0=episode0,
        returns=returns,
        lengths=rng.integers(1, 200, size=(n_seeds, n)),
        truncated=rng.random((n_seeds, n)) < 0.1,
        entropy=entropy,
        epsilon=np.full(n, 0.1),
    )


def growing(seed: int, n_seeds: int = 7, sizes=GROWTH):
    """Snapshots of one run after each chunk (its arrays start small and double)."""
    rng = np.random.default_rng(seed)
    history = History(n_seeds, capacity=4)
    for size in sizes:
        history.append(chunk(rng, history.n, n_seeds, size), HYPER, 0)
        yield history.view()


def grown(seed: int, n_episodes: int, n_seeds: int = 7) -> History:
    rng = np.random.default_rng(seed)
    history = History(n_seeds, capacity=n_episodes)
    history.append(chunk(rng, 0, n_seeds, n_episodes), HYPER, 0)
    return history


def assert_same_curve(got, want):
    """The same points (x exactly for episodes, to 1e-12 for steps), NaN where NaN, values to 1e-12."""
    for a, b in zip(got, want):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        scale = np.nanmax(np.abs(b[np.isfinite(b)]), initial=1.0)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale)


def series_tuple(s):
    return s.x, s.mean, s.lo, s.hi


def key() -> str:
    return f"run-{uuid.uuid4().hex}"


@pytest.mark.parametrize("recent", [None, 150])
@pytest.mark.parametrize("x_axis", ["episodes", "steps"])
@pytest.mark.parametrize("band", ["std", "sem", "ci95"])
@pytest.mark.parametrize("smoothing", ["ema", "window", "none"])
def test_a_keyed_curve_equals_a_fresh_one_as_the_run_grows(smoothing, band, x_axis, recent):
    run = key()
    for metric in figures.METRICS:
        opts = figures.CurveOptions(
            metric=metric, x_axis=x_axis, smoothing=smoothing, ema_weight=0.97, window=15, band=band, recent=recent
        )
        opts = figures.CurveOptions(**{**opts.__dict__, "max_points": 64})  # thinned from the third chunk on
        for snap in growing(seed=1):
            got = figures.curve_series("r", snap, opts, key=run)
            want = figures.curve_series("r", snap, opts)
            if x_axis == "episodes":
                np.testing.assert_array_equal(got.x, want.x)  # the same thinned episodes
            assert_same_curve(series_tuple(got), series_tuple(want))


def test_the_whole_resolution_curve_matches_too():
    run = key()
    opts = figures.CurveOptions(x_axis="steps", ema_weight=0.999)
    for snap in growing(seed=2):
        got = figures.summarise(snap, opts, key=run)
        assert len(got.x) == snap.n
        assert_same_curve(got, figures.summarise(snap, opts))
        np.testing.assert_array_equal(got.x, snap.steps().mean(axis=0))  # integer sums: exact


EVENTS = (
    Event(3, "beta", 2.0),
    Event(500, "edit", 1),
    Event(900, "epsilon", 0.2),
)


def figures_as_the_run_grows(opts: figures.CurveOptions):
    """(keyed, fresh) charts of two runs after each of their chunks."""
    runs = [key(), key()]
    for snaps in zip(growing(seed=3), growing(seed=4, n_seeds=3)):
        fresh = [figures.CurveSource(f"run {i}", s, events=EVENTS) for i, s in enumerate(snaps)]
        keyed = [figures.CurveSource(f"run {i}", s, events=EVENTS, key=k) for i, (s, k) in enumerate(zip(snaps, runs))]
        yield figures.curves_figure(keyed, opts), figures.curves_figure(fresh, opts)


@pytest.mark.parametrize("x_axis", ["episodes", "steps"])
def test_a_keyed_figure_equals_a_fresh_one_with_its_event_marks(x_axis):
    opts = figures.CurveOptions(x_axis=x_axis, recent=300, max_points=80)
    marked = 0
    for got, want in figures_as_the_run_grows(opts):
        assert [t.name for t in got.data] == [t.name for t in want.data]
        for a, b in zip(got.data, want.data):
            assert list(a.text if a.text is not None else []) == list(b.text if b.text is not None else [])
            assert_same_curve((a.x, a.y), (b.x, b.y))
        marked += sum(t.name == "changes" for t in got.data)
    assert marked > 0


def test_a_moving_window_figure_is_the_fresh_one_to_the_last_bit():
    """A moving window carries its running sums, so a keyed chart serialises identically."""
    opts = figures.CurveOptions(x_axis="steps", smoothing="window", recent=300, max_points=80)
    for got, want in figures_as_the_run_grows(opts):
        assert got.to_json() == want.to_json()


def test_keyed_curves_are_read_only_and_later_growth_leaves_them_as_they_were():
    run, opts = key(), figures.CurveOptions()
    snaps = list(growing(seed=5))
    first = figures.summarise(snaps[3], opts, key=run)
    kept = [a.copy() for a in first]
    with pytest.raises(ValueError, match="read-only"):
        first.mean[0] = 0.0
    figures.summarise(snaps[-1], opts, key=run)
    figures.summarise(grown(seed=6, n_episodes=50), opts, key=run)  # another history: a restart
    for a, b in zip(first, kept):
        np.testing.assert_array_equal(a, b)


def test_a_growing_run_is_extended_in_place_not_recomputed():
    cache = CurveCache(budget_bytes=2**30)
    curves = [cache.curve("run", snap, SPEC) for snap in growing(seed=15, sizes=[100, 1, 1, 50])]
    assert all(np.shares_memory(curves[1].mean, c.mean) for c in curves[2:])  # 101 columns: room for 200
    assert len(cache) == 1


@pytest.mark.parametrize(
    "other",
    [
        pytest.param(lambda: grown(seed=8, n_episodes=1500), id="another-run-longer"),
        pytest.param(lambda: grown(seed=8, n_episodes=1020), id="another-run-as-long"),
        pytest.param(lambda: grown(seed=8, n_episodes=40), id="another-run-shorter"),
        pytest.param(lambda: grown(seed=7, n_episodes=1500, n_seeds=5), id="fewer-seeds"),
        pytest.param(lambda: list(growing(seed=7))[4], id="an-older-snapshot"),
    ],
)
@pytest.mark.parametrize("smoothing", ["ema", "window"])
def test_a_different_history_under_the_same_key_is_recomputed_not_mixed(other, smoothing):
    run = key()
    opts = figures.CurveOptions(x_axis="steps", smoothing=smoothing)
    *_, cached = growing(seed=7)
    before = figures.summarise(cached, opts, key=run)
    history = other()
    recomputed = figures.summarise(history, opts, key=run)
    assert_same_curve(recomputed, figures.summarise(history, opts))
    assert not np.shares_memory(recomputed.mean, before.mean)
    assert_same_curve(figures.summarise(cached, opts, key=run), figures.summarise(cached, opts))


@pytest.mark.parametrize("field", ["returns", "lengths"])
def test_a_history_whose_last_cached_episode_changed_is_recomputed(field):
    run, opts = key(), figures.CurveOptions(metric="return", x_axis="steps")
    history = grown(seed=9, n_episodes=300)
    figures.summarise(history.view(), opts, key=run)
    changed = history.copy()
    getattr(changed, field)[0, 299] += 1  # one seed's last episode
    assert_same_curve(figures.summarise(changed, opts, key=run), figures.summarise(changed, opts))


def test_the_budget_evicts_least_recently_used_curves_and_is_never_exceeded():
    history = grown(seed=10, n_episodes=1000)
    probe = CurveCache(budget_bytes=2**30)
    probe.curve("probe", history, SPEC)
    size = probe.nbytes
    assert size >= 4 * 8 * 1000  # x, mean, lo, hi per episode
    cache = CurveCache(budget_bytes=int(2.5 * size))
    first = []
    for i in range(5):
        first.append(cache.curve(f"run {i}", history, SPEC))
        assert cache.nbytes <= cache.budget_bytes
    assert len(cache) == 2
    kept = lambda i: np.shares_memory(cache.curve(f"run {i}", history, SPEC).mean, first[i].mean)
    assert kept(4)  # still cached: the same arrays come back (runs 3 then 4, by last use)
    again = cache.curve("run 0", history, SPEC)  # dropped long ago: recomputed; evicts run 3
    assert not np.shares_memory(again.mean, first[0].mean)
    assert_same_curve(again, figures.summarise(history, FRESH))
    assert kept(4)
    assert not kept(3)  # it was the least recently used
    assert cache.nbytes <= cache.budget_bytes and len(cache) == 2


def test_a_curve_larger_than_the_budget_is_returned_but_not_kept():
    cache = CurveCache(budget_bytes=1000)
    for snap in growing(seed=11):
        assert_same_curve(cache.curve("big", snap, SPEC), figures.summarise(snap, FRESH))
        assert cache.nbytes <= 1000
    assert len(cache) == 0
    with pytest.raises(ValueError, match=">= 0"):
        CurveCache(budget_bytes=-1)


def test_arrays_are_counted_at_their_capacity_which_doubles():
    cache = CurveCache(budget_bytes=2**30)
    history = History(3, capacity=1)
    rng = np.random.default_rng(12)
    sizes = []
    for n in (100, 1, 1, 300):
        history.append(chunk(rng, history.n, 3, n), HYPER, 0)
        cache.curve("run", history.view(), SPEC)
        sizes.append(cache.nbytes)
    assert sizes[1] - sizes[0] == 4 * 8 * 100  # 100 -> 200 columns of x, mean, lo, hi
    assert sizes[2] == sizes[1]  # room already there
    assert sizes[3] - sizes[2] == 4 * 8 * 202  # 200 -> 402: what was asked, beyond double


@pytest.mark.parametrize(("env", "budget"), [(None, 256 * 2**20), ("1.5", 3 * 2**19)])
def test_the_process_wide_budget_is_256_mib_unless_the_environment_says(env, budget):
    environ = {k: v for k, v in os.environ.items() if k != "RLINF_CURVE_CACHE_MB"}
    if env is not None:
        environ["RLINF_CURVE_CACHE_MB"] = env
    code = "from rlinf.viz import curve_cache; print(curve_cache.CACHE.budget_bytes)"
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True, text=True, check=True)
    assert int(out.stdout) == budget


def test_threads_sharing_a_cache_each_get_their_own_history_s_curve():
    """Readers on four threads draw two runs a trainer thread is growing, through a cache small
    enough to evict as they go; every curve equals the fresh one and the budget holds throughout."""
    rngs = [np.random.default_rng(13), np.random.default_rng(14)]
    runs = [History(5, capacity=8), History(5, capacity=8)]
    lock, done = threading.Lock(), threading.Event()
    specs = [
        (Spec(field, x_axis, "ema", 0.9, "sem"), figures.CurveOptions(metric=m, x_axis=x_axis, band="sem"))
        for (m, (field, _)), x_axis in itertools.product(figures.METRICS.items(), ("episodes", "steps"))
    ]
    cache = CurveCache(budget_bytes=6 * 4 * 8 * 2048)
    failures = []

    def train():
        for size in [3, 40, 1, 200, 7, 500, 90, 800, 60] * 2:
            with lock:
                for rng, history in zip(rngs, runs):
                    history.append(chunk(rng, history.n, 5, size), HYPER, 0)
        done.set()

    def read(worker: int):
        try:
            while True:
                finished = done.is_set()
                with lock:
                    snaps = [h.view() for h in runs]
                for i, (spec, opts) in enumerate(specs):
                    run = (worker + i) % 2
                    assert_same_curve(cache.curve(f"run {run}", snaps[run], spec), figures.summarise(snaps[run], opts))
                    assert cache.nbytes <= cache.budget_bytes
                if finished:
                    return
        except Exception as exc:  # handed to the main thread, which fails the test with it
            failures.append(exc)

    threads = [threading.Thread(target=train)] + [threading.Thread(target=read, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures[0]
    assert 0 < len(cache) < len(specs) * 2
