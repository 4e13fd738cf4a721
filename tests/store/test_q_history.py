"""The run store's bounded Q history (``q_history``): written with every chunk of real training,
thinned to MAX_Q_SNAPSHOTS, gone with its run, absent from an older store without harm."""

from __future__ import annotations

import math
import sqlite3
import time
from pathlib import Path

import numpy as np

from rlinf.core.config import TrainConfig
from rlinf.core.dp_steps import record
from rlinf.core.policy import logsumexp
from rlinf.live import RunManager
from rlinf.store.catalog import open_store
from rlinf.store.learner import episode_gaps, load_learner
from rlinf.store.runstore import MAX_Q_SNAPSHOTS, RunStore
from rlinf.store.saving import train_and_save

CHUNK = 50  # training.train's chunk of episodes: one snapshot per chunk before thinning


def kept_by_reference(n_chunks: int) -> list[int]:
    """The episodes the thinning should keep, in plain Python: after each chunk add its episode,
    then while too many, drop the interior one whose neighbours are closest in log(1 + episode)."""
    kept: list[int] = []
    for c in range(1, n_chunks + 1):
        kept.append(c * CHUNK)
        while len(kept) > MAX_Q_SNAPSHOTS:
            spans = [math.log1p(kept[j + 1]) - math.log1p(kept[j - 1]) for j in range(1, len(kept) - 1)]
            kept.pop(1 + spans.index(min(spans)))
    return kept


def test_training_keeps_a_bounded_increasing_history_ending_at_the_latest_q(tmp_path: Path) -> None:
    store = open_store(tmp_path / "runs.sqlite")
    config = TrainConfig(env="CliffWalking-v1", algo="q", episodes=80 * CHUNK, seeds=2, max_steps=200)
    train_and_save(config, store, "long")
    episodes, q = store.q_history("long")
    state = store.load_state("long")
    assert len(episodes) == MAX_Q_SNAPSHOTS and q.shape == (MAX_Q_SNAPSHOTS, 48, 4)
    assert np.all(np.diff(episodes) > 0) and episodes[0] == CHUNK and episodes[-1] == config.episodes
    assert episodes.tolist() == kept_by_reference(80)
    assert episodes[1] - episodes[0] < episodes[-1] - episodes[-2]  # early learning densest
    np.testing.assert_array_equal(q[-1], (state.q[0] + state.q[1]) / 2)
    assert not np.array_equal(q[0], q[-1])  # the first snapshot is of an earlier, different Q


def test_a_short_run_keeps_every_chunk(tmp_path: Path) -> None:
    store = open_store(tmp_path / "runs.sqlite")
    config = TrainConfig(
        env="CliffWalkingSlippery-v1", algo="soft", beta=10.0, episodes=5 * CHUNK, seeds=3, max_steps=300
    )
    train_and_save(config, store, "short")
    episodes, q = store.q_history("short")
    assert episodes.tolist() == [50, 100, 150, 200, 250]
    np.testing.assert_allclose(q[-1], store.load_state("short").q.sum(axis=0) / 3, rtol=1e-15)
    learner = load_learner(store, "short")
    assert learner.episodes.tolist() == episodes.tolist()
    np.testing.assert_array_equal(learner.q_history, q)


def test_deleting_a_run_deletes_its_history(tmp_path: Path) -> None:
    path = tmp_path / "runs.sqlite"
    store = open_store(path)
    for run_id in ("gone", "kept"):
        train_and_save(TrainConfig(env="CliffWalking-v1", algo="q", episodes=2 * CHUNK, max_steps=200), store, run_id)
    assert store.delete(["gone"]) == 1
    with sqlite3.connect(path) as conn:
        rows = conn.execute("SELECT run_id, COUNT(*) FROM q_history GROUP BY run_id").fetchall()
    assert rows == [("kept", 2)]


def test_an_older_store_without_the_table_opens_lists_and_has_no_history(tmp_path: Path) -> None:
    path = tmp_path / "runs.sqlite"
    store = RunStore(path)
    config = TrainConfig(env="CliffWalking-v1", algo="q", episodes=3 * CHUNK, seeds=2, max_steps=200)
    train_and_save(config, store, "old")
    with sqlite3.connect(path) as conn:  # the file as an rlinf before the history wrote it
        conn.execute("DROP TABLE q_history")
    assert store.q_history("old")[0].size == 0  # read while the table is missing (a read-only old file)
    learner = load_learner(store, "old")
    assert learner.episodes.tolist() == [3 * CHUNK]  # the latest state stands in as the one snapshot
    np.testing.assert_array_equal(learner.q_history[0], store.load_state("old").q.mean(axis=0))
    store.close()

    reopened = RunStore(path)  # a writable old file gains the table on open
    assert [r.run_id for r in reopened.list_runs()] == ["old"]
    with sqlite3.connect(path) as conn:
        assert conn.execute("PRAGMA user_version").fetchone()[0] == 1
        assert conn.execute("SELECT COUNT(*) FROM q_history").fetchone()[0] == 0
    train_and_save(config, reopened, "new")
    assert reopened.q_history("new")[0].tolist() == [50, 100, 150]
    reopened.close()


def test_a_live_run_records_its_history_as_it_saves(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "runs.sqlite")
    manager = RunManager(store=store)
    try:
        live = manager.start(TrainConfig(env="CliffWalking-v1", algo="q", episodes=3000, seeds=2, max_steps=200))
        live.join(60)
        assert not live.alive
        snap = live.snapshot()
        episodes, q = store.q_history(live.run_id)
        assert 1 <= len(episodes) <= MAX_Q_SNAPSHOTS and np.all(np.diff(episodes) > 0)
        assert episodes[-1] == snap.episodes_done == 3000
        np.testing.assert_array_equal(q[-1], (snap.q[0] + snap.q[1]) / 2)
    finally:
        manager.stop_all()
        store.close()


def test_a_soft_run_tweaked_in_beta_shows_each_snapshot_in_the_units_it_was_learned_in(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "runs.sqlite")
    manager = RunManager(store=store)
    try:
        config = TrainConfig(env="CliffWalking-v1", algo="soft", beta=10.0, episodes=1200, seeds=2, max_steps=200)
        live = manager.start(config, throttle=600.0)
        while live.snapshot().episodes_done < 300:
            time.sleep(0.02)
        live.set_params(beta=2.0)
        live.join(60)
        assert not live.alive
        learner = load_learner(store, live.run_id)
        ((tweaked_at, beta),) = learner.beta_changes
        assert beta == 2.0 and learner.beta == 2.0 and 300 <= tweaked_at < 1200
        before = [i for i, e in enumerate(learner.episodes) if e <= tweaked_at]
        after = [i for i, e in enumerate(learner.episodes) if e > tweaked_at]
        assert before and after
        for i, scale in [(before[-1], 10.0), (after[0], 2.0), (len(learner.episodes) - 1, 2.0)]:
            v, _ = learner.snapshot(i)
            expected = np.where(learner.mdp.terminal, 0.0, logsumexp(learner.q_history[i]) / scale)
            np.testing.assert_allclose(v, expected)
    finally:
        manager.stop_all()
        store.close()


def test_an_as_printed_run_is_loaded_in_its_own_convention(tmp_path: Path) -> None:
    """The learner carries the run's mode: its V(goal) is the log|A| it bootstraps from, its greedy
    ties go to the first index, and it has reached the solver as printed, not the corrected one."""
    store = open_store(tmp_path / "runs.sqlite")
    config = TrainConfig(env="CliffWalking-v1", algo="soft", beta=10.0, episodes=3000, seeds=2, as_printed=True)
    train_and_save(config, store, "printed")
    train_and_save(TrainConfig(env="CliffWalking-v1", algo="q", episodes=30, as_printed=True), store, "printed-q")
    train_and_save(TrainConfig(env="CliffWalking-v1", algo="q", episodes=30), store, "corrected-q")
    soft, hard, plain = (load_learner(store, r) for r in ("printed", "printed-q", "corrected-q"))
    assert soft.as_printed and hard.as_printed and not plain.as_printed
    goal = int(np.flatnonzero(soft.mdp.terminal)[0])
    assert soft.picture(None)[0][goal] == np.log(4) / 10.0  # log Σ_a exp 0 over a never-updated row, / β

    def gap(as_printed: bool) -> float:
        rec = record(soft.mdp, "soft", beta=10.0, gamma=0.95, max_sweeps=5000, as_printed=as_printed)
        return float(episode_gaps(soft, rec)[-1])

    assert gap(True) < 1e-6 and gap(False) > 0.1

    for learner in (hard, plain):
        q = learner.q[0]
        tied = np.sum(q == q.max(axis=1, keepdims=True), axis=1) > 1
        assert tied.sum() > 5
        pi = learner.picture(None)[1]
        if learner.as_printed:  # np.argmax: all of π on the first maximising action
            np.testing.assert_array_equal(pi, np.eye(4)[[int(np.argmax(row)) for row in q]])
        else:  # ties split evenly
            np.testing.assert_array_equal(pi[tied].max(axis=1) < 1, True)
