"""Training written to the run store: a run trained chunk by chunk with each chunk saved (through
the one training loop, ``training.train``), a run trained elsewhere saved whole, and the check
that a sweep's runs are new before anything trains.
"""

from __future__ import annotations

from collections.abc import Sequence

from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.progress import Progress, go_on
from rlinf.core.training import TrainingRun, train
from rlinf.store.runstore import RunStore

CHUNK_EPISODES = 50
"""Episodes per stored chunk of :func:`train_and_save` (``training.train``'s default chunk)."""


def train_and_save(
    config: TrainConfig,
    store: RunStore,
    run_id: str,
    *,
    label: str = "",
    on_progress: Progress | None = None,
    start: TrainingRun | None = None,
) -> TrainingRun:
    """``training.train`` with each chunk written to the store (one transaction per chunk), then
    ``on_progress(episodes_done, episodes)``: False stops the run there, as ``stopped``.

    The world is built (``start``, or ``TrainingRun.start``) before the run is created, so a bad
    env or config raises with nothing stored. ``start`` is a fresh run of ``config`` built by the caller."""
    run = start if start is not None else TrainingRun.start(config, run_id)
    store.create_run(run_id, config.to_dict(), label=label)
    saved = 0

    def save(done: int, total: int) -> bool:
        nonlocal saved
        store.append_chunk(
            run.run_id,
            run.episode_table(saved),
            q=run.state.q,
            rng=run.state.rng,
            visits=run.state.visits,
            episodes_done=run.episodes_done,
        )
        saved = run.episodes_done
        return go_on(on_progress, done, total)

    try:
        train(config, chunk_episodes=CHUNK_EPISODES, on_progress=save, start=run)
    except KeyboardInterrupt:
        store.set_status(run_id, "stopped")
        raise
    except Exception as exc:
        store.set_status(run_id, "error", f"{type(exc).__name__}: {exc}")
        raise
    store.set_status(run_id, "done" if run.episodes_done >= config.episodes else "stopped")
    return run


def distinct_run_ids(configs: Sequence[TrainConfig]) -> list[str]:
    """The default run ids of ``configs``, or ConfigError naming any given twice (a β repeated);
    needs no store, so it is checked before one is opened."""
    run_ids = [config.default_run_id() for config in configs]
    twice = sorted({r for r in run_ids if run_ids.count(r) > 1})
    if twice:
        raise ConfigError(f"the sweep trains run(s) {', '.join(map(repr, twice))} twice: give each beta once")
    return run_ids


def check_new_runs(store: RunStore, configs: Sequence[TrainConfig]) -> list[str]:
    """The default run ids of ``configs`` (what a sweep's ``--save`` stores), or ConfigError naming
    those already in the store or given twice, so a save can be refused before anything trains."""
    run_ids = distinct_run_ids(configs)
    stored = {record.run_id for record in store.list_runs()}
    taken = [r for r in run_ids if r in stored]
    if taken:
        raise ConfigError(
            f"run(s) {', '.join(map(repr, taken))} already in the run store {store.path}: delete them "
            "(rlinf runs delete ID ...), sweep with another --seed, or set RLINF_DB to another store; "
            "nothing was trained"
        )
    return run_ids


def save_trained(store: RunStore, run: TrainingRun, *, label: str = "") -> None:
    """A run trained elsewhere (a sweep's config, whole) kept in the store in one chunk, done."""
    store.create_run(run.run_id, run.config.to_dict(), label=label)
    store.append_chunk(
        run.run_id,
        run.episode_table(),
        q=run.state.q,
        rng=run.state.rng,
        visits=run.state.visits,
        episodes_done=run.episodes_done,
    )
    store.set_status(run.run_id, "done" if run.episodes_done >= run.config.episodes else "stopped")
