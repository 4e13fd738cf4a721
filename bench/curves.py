"""Server time of the Train page's learning curves while runs grow, without and with the curve cache.

    .venv/bin/python -m bench.curves [--runs 4] [--seeds 100] [--chunk 2000] [--episodes 50000]
                                     [--x-axis episodes|steps]

A tick is what one refresh of the live view draws: the return, length and entropy charts
(``figures.curves_figure``, event marks included) of every run, after each run's history grew by
``--chunk`` episodes. Without a key every tick smooths and summarises every seed's whole history;
with the run id as key (``CurveSource.key``) it extends the cached curves by the new episodes.
The histories are real ``History`` objects filled with random episodes, so no training is timed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from rlinf.core.algorithms import ChunkResult, Hyper
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.viz import figures

HYPER = Hyper(algo="q", alpha=0.5, gamma=0.99, beta=1.0, eps_start=1.0, eps_end=0.05, eps_decay=0.001, max_steps=500)
EVENTS = (Event(1000, "beta", 2.0),)


def random_chunk(rng: np.random.Generator, episode0: int, n_seeds: int, n: int) -> ChunkResult:
    return ChunkResult(
        episode0=episode0,
        returns=rng.normal(-13.0, 5.0, size=(n_seeds, n)),
        lengths=rng.integers(13, 200, size=(n_seeds, n)),
        truncated=np.zeros((n_seeds, n), dtype=np.bool_),
        entropy=rng.gamma(2.0, 0.3, size=(n_seeds, n)),
        epsilon=np.full(n, 0.05),
    )


def tick(snaps: list[History], opts: figures.CurveOptions, cached: bool) -> float:
    """Seconds to build the three charts of every run, as one refresh of the page does."""
    sources = [
        figures.CurveSource(f"run {i}", s, events=EVENTS, key=f"run-{i}" if cached else None)
        for i, s in enumerate(snaps)
    ]
    t0 = time.perf_counter()
    for metric in figures.METRICS:
        y_scale = opts.y_scale if metric == "return" else "linear"
        figures.curves_figure(sources, figures.CurveOptions(**{**opts.__dict__, "metric": metric, "y_scale": y_scale}))
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--chunk", type=int, default=2000, help="episodes each run gains per tick")
    parser.add_argument("--episodes", type=int, default=50_000, help="episodes per run at the last tick")
    parser.add_argument("--x-axis", choices=("episodes", "steps"), default="episodes")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    histories = [History(args.seeds, args.chunk) for _ in range(args.runs)]
    opts = figures.CurveOptions(x_axis=args.x_axis)
    without, with_cache = [], []
    while histories[0].n < args.episodes:
        size = min(args.chunk, args.episodes - histories[0].n)
        for h in histories:
            h.append(random_chunk(rng, h.n, args.seeds, size), HYPER, 0)
        snaps = [h.view() for h in histories]  # what a refresh reads of a training run
        with_cache.append(tick(snaps, opts, cached=True))
        without.append(tick(snaps, opts, cached=False))

    ms = lambda t: f"mean {statistics.mean(t) * 1e3:.0f} ms a tick, last tick {t[-1] * 1e3:.0f} ms"
    print(
        f"curves, {args.runs} runs x {args.seeds} seeds, +{args.chunk} episodes a tick up to {histories[0].n} "
        f"({len(without)} ticks), x axis {args.x_axis}, 3 charts a tick:"
    )
    print(f"  without the cache: {ms(without)}")
    print(f"  with the cache:    {ms(with_cache)}")
    print(
        f"  ratio (without / with): mean {statistics.mean(without) / statistics.mean(with_cache):.1f}x, "
        f"last tick {without[-1] / with_cache[-1]:.1f}x"
    )


if __name__ == "__main__":
    main()
