"""Faults the dashboard's engine must survive: Stop in the middle of a long chunk, hundreds of
start/stop cycles, the run cap, a run whose training fails, a run store that fails, is removed or
made read-only while runs train, the idle timeout, and bad input. Real threads, real SQLite,
real kernels; each ends in a clear message, other runs unaffected, nothing already saved lost."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core import algorithms, blocks
from rlinf.core.algorithms import train_chunk
from rlinf.core.blocks import train_blocks
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.mdp import EnvError
from rlinf.core.training import TrainingRun
from rlinf.core.warmup import warm_kernels as warm_up
from rlinf.live import CapacityError, LiveRun, RunManager
from rlinf.live import manager as live_manager
from rlinf.store.runstore import RunStore
from tests.unprivileged import run_unprivileged

ROOT = Path(__file__).resolve().parents[2]
APP = str(ROOT / "app.py")
LONG = dict(episodes=1_000_000)  # never finishes within a test: only Stop (or a fault) ends it
WANDERER = TrainConfig(algo="soft", beta=1.0, seeds=10, **LONG)
"""Soft Q at β = 1 wanders: its episodes run for thousands of steps, up to the 10,000-step cap."""
ABOVE_START = 24  # the CliffWalking cell right above the start, entered in the first episodes


@pytest.fixture(scope="module", autouse=True)
def warm() -> None:
    """Load the kernel and start the shared kernel pools' threads, so they are in every baseline."""
    warm_up()
    run = TrainingRun.start(TrainConfig(seeds=4, episodes=1, max_steps=5))
    train_chunk(run.mdp, run.state, run.hyper, 1)
    train_blocks(run.mdp, run.state, run.hyper, 1)  # the per-core pool live runs train on
    for pool in (algorithms._POOL, blocks._POOL):  # every worker thread of both pools, now
        workers = pool._max_workers
        barrier = threading.Barrier(workers)
        for future in [pool.submit(barrier.wait, 10) for _ in range(workers)]:
            future.result()


@pytest.fixture()
def store(tmp_path: Path):
    with RunStore(tmp_path / "runs.sqlite") as s:
        yield s


@pytest.fixture()
def manager(store: RunStore):
    mgr = RunManager(max_active=8, store=store)
    yield mgr
    mgr.stop_all()


def wait_until(predicate, timeout: float = 20.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not met within {timeout} s")
        time.sleep(0.02)


def run_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("rlinf-run-")]


def threads_back_to(baseline: int, timeout: float = 10.0) -> None:
    now = lambda: f"{threading.active_count()}: {[t.name for t in threading.enumerate()]}"
    wait_until(
        lambda: not run_threads() and threading.active_count() <= baseline,
        timeout,
        f"thread count back to {baseline} (now {now()})",
    )


def stored_rows(store: RunStore, run_id: str) -> dict[str, np.ndarray]:
    return store.episodes([run_id])


def assert_store_matches(store: RunStore, live: LiveRun) -> None:
    """The store holds exactly the run's history: every episode of every seed, no holes, its Q."""
    snap = live.snapshot()
    rows = stored_rows(store, live.run_id)
    n, k = snap.history.n, snap.config.seeds
    assert store.get_run(live.run_id).episodes_done == n
    assert len(rows["seed"]) == n * k
    np.testing.assert_array_equal(rows["episode"], np.tile(np.arange(n), k))
    np.testing.assert_array_equal(rows["return"], snap.history.returns.ravel())
    state = store.load_state(live.run_id)
    if n:
        np.testing.assert_array_equal(state.q, snap.q)


# ------------------------------------------------------------------ stop in the middle of a chunk
# How quickly Stop takes effect is measured by bench/stop_latency.py; these check what it leaves.
def test_stop_in_the_middle_of_long_chunks_leaves_a_consistent_run(manager, store):
    baseline = threading.active_count()
    for delay in (0.0, 0.03, 0.15, 0.4):  # the first chunk (sized by guess), then adapted ones
        live = manager.start(WANDERER)
        time.sleep(delay)
        live.stop()
        live.join(60)
        assert not live.alive
        snap = live.snapshot()
        assert snap.status == "stopped" and snap.error is None and snap.warning is None
        assert np.isfinite(snap.q).all() and snap.history.n < WANDERER.episodes
        assert_store_matches(store, live)
        assert store.get_run(live.run_id).status == "stopped"
    threads_back_to(baseline)


def test_stop_after_episodes_turn_long_inside_a_chunk_sized_for_short_ones(manager, store):
    live = manager.start(TrainConfig(algo="soft", beta=10.0, seeds=10, **LONG))
    wait_until(lambda: live.snapshot().episodes_done > 3000, what="short episodes at β = 10")
    live.set_params(beta=1.0)  # the last chunks held ~1,000 episodes of ~17 steps: now ~5,000 steps
    wait_until(lambda: live.snapshot().events, what="the tweak applied")
    assert live.snapshot().hyper.beta == 1.0
    changed_at = live.snapshot().events[0].episode
    wait_until(lambda: live.snapshot().episodes_done > changed_at, what="a chunk trained at β = 1")
    live.stop()
    live.join(60)
    assert not live.alive
    snap = live.snapshot()
    assert snap.status == "stopped" and [e.param for e in snap.events] == ["beta"]
    assert (snap.history.beta[snap.events[0].episode :] == 1.0).all()
    assert_store_matches(store, live)


def test_stop_ends_a_throttled_wait(manager):
    live = manager.start(TrainConfig(**LONG), throttle=1e-3)  # one episode, then 1000 s idle
    wait_until(lambda: live.snapshot().episodes_done >= 1)
    live.stop()
    live.join(60)  # well before the idle wait would have ended by itself
    assert not live.alive and live.snapshot().status == "stopped"


def test_a_cancelled_chunk_leaves_no_trace_so_results_do_not_depend_on_it():
    config = TrainConfig(algo="soft", env="CliffWalkingSlippery-v1", seeds=3, episodes=40)
    whole = TrainingRun.start(config)
    whole.step(config.episodes)
    run = TrainingRun.start(config)
    cancel = np.zeros(1, np.uint8)
    timer = threading.Timer(0.01, cancel.fill, (1,))
    timer.start()
    before = run.state.copy()
    assert train_chunk(run.mdp, run.state, run.hyper, 10_000, cancel) is None  # ~1 s of work
    timer.join()
    for name in ("q", "rng", "visits"):
        np.testing.assert_array_equal(getattr(run.state, name), getattr(before, name))
    assert run.state.episode == before.episode
    cancel[0] = 0
    first, rest = (train_chunk(run.mdp, run.state, run.hyper, n, cancel) for n in (15, 25))
    for name in ("q", "rng", "visits"):
        np.testing.assert_array_equal(getattr(run.state, name), getattr(whole.state, name))
    np.testing.assert_array_equal(np.hstack([first.returns, rest.returns]), whole.history.returns)


# ------------------------------------------------------------------------- many start/stop cycles
def test_hundreds_of_start_stop_cycles_leak_nothing(manager, store):
    baseline, fds = threading.active_count(), len(os.listdir("/proc/self/fd"))
    manager.max_active = 3
    config = TrainConfig(episodes=200, max_steps=50)
    started = []
    for i in range(300):
        live = manager.start(config.with_(seed=i % 7))
        if i % 3:
            live.stop()  # at once, or after a first chunk, or after it finished: all the same
        else:
            live.pause()
            live.stop()
        started.append(live)
    threads_back_to(baseline)
    assert manager.active() == [] and manager.free_slots() == 3
    records = {r.run_id: r for r in store.list_runs()}
    assert set(records) == {live.run_id for live in started}
    for live in started:
        snap = live.snapshot()
        assert snap.status in ("stopped", "done") and snap.error is None and snap.warning is None
        assert records[live.run_id].status == snap.status
        assert records[live.run_id].episodes_done == snap.history.n
    assert len(os.listdir("/proc/self/fd")) <= fds + 5  # each worker's SQLite connection closed


# ---------------------------------------------------------------------------------------- the cap
def test_the_cap_counts_running_and_paused_runs_and_frees_a_slot_on_stop(manager):
    manager.max_active = 2
    first, second = manager.start(TrainConfig(**LONG)), manager.start(TrainConfig(**LONG))
    second.pause()
    with pytest.raises(CapacityError) as err:
        manager.start(TrainConfig(**LONG))
    message = str(err.value)
    assert "\n" not in message and "cap is 2" in message and "stop" in message
    assert len(manager.runs()) == 2
    first.stop()  # frees its slot at once: no need to wait for the thread
    third = manager.start(TrainConfig(**LONG))
    assert third.snapshot().status == "running" and second.snapshot().status == "paused"
    with pytest.raises(CapacityError):
        manager.start(TrainConfig(**LONG))


def test_concurrent_starts_cannot_pass_the_cap(manager):
    manager.max_active = 3
    barrier = threading.Barrier(8)
    outcomes: list[object] = []

    def start() -> None:
        barrier.wait()
        try:
            outcomes.append(manager.start(TrainConfig(**LONG)))
        except CapacityError as exc:
            outcomes.append(exc)

    threads = [threading.Thread(target=start) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert sum(isinstance(o, LiveRun) for o in outcomes) == 3
    assert sum(isinstance(o, CapacityError) for o in outcomes) == 5
    assert len(manager.active()) == 3 == len(run_threads())


# ------------------------------------------------------------------------------ a run that fails
def test_a_run_whose_training_fails_shows_the_error_and_others_finish(manager, store):
    doomed = manager.start(TrainConfig(**LONG))
    other = manager.start(TrainConfig(algo="soft", seeds=2, episodes=400, max_steps=300))
    wait_until(lambda: doomed.snapshot().episodes_done > 0)
    doomed.edit_cell(CellEdit(ABOVE_START, "reward", -1.7e308))  # finite, but twice is -inf
    wait_until(lambda: doomed.snapshot().status == "error", what="the run to fail")
    snap = doomed.snapshot()
    assert snap.error.startswith("DivergenceError: q training overflowed to inf/NaN")
    assert "use smaller rewards" in snap.error and "\n" not in snap.error
    assert np.isfinite(snap.q).all()  # the failed chunk left no trace: the last good Q stays
    # the snapshot says "error" as the worker publishes it; the store's row follows in its own
    # transaction, so wait on the stored status rather than read it at once
    wait_until(lambda: store.get_run(doomed.run_id).status == "error", what="the store to record the error")
    assert store.get_run(doomed.run_id).error == snap.error
    assert_store_matches(store, doomed)
    other.join(30)
    assert other.snapshot().status == "done" and other.snapshot().warning is None
    assert_store_matches(store, other)


class FlakyStore(RunStore):
    """A real store whose chunk writes fail for some runs while ``broken`` names them."""

    broken: set[str] = set()

    def append_chunk(self, run_id: str, rows, **kwargs) -> None:
        if run_id in self.broken:
            raise RuntimeError(f"simulated disk fault writing {run_id}")
        super().append_chunk(run_id, rows, **kwargs)


def test_a_failing_store_warns_keeps_training_and_catches_up_without_holes(tmp_path, monkeypatch):
    monkeypatch.setattr(live_manager, "STORE_RETRY_SECONDS", 0.05)
    flaky = FlakyStore(tmp_path / "runs.sqlite")
    manager = RunManager(store=flaky)
    try:
        hit = manager.start(TrainConfig(**LONG), throttle=200)
        spared = manager.start(TrainConfig(**LONG), throttle=200)
        wait_until(lambda: flaky.get_run(hit.run_id).episodes_done > 0)
        flaky.broken = {hit.run_id}
        wait_until(lambda: hit.snapshot().warning is not None, what="a warning")
        expected = f"not saved to the run store: simulated disk fault writing {hit.run_id}"
        assert hit.snapshot().warning == expected
        stuck, spared_saved = (flaky.get_run(r.run_id).episodes_done for r in (hit, spared))
        wait_until(lambda: hit.snapshot().episodes_done > stuck + 40, what="training on")
        wait_until(lambda: flaky.get_run(spared.run_id).episodes_done > spared_saved + 40, what="saving on")
        assert hit.snapshot().status == "running" and spared.snapshot().warning is None
        assert flaky.get_run(hit.run_id).episodes_done == stuck
        flaky.broken = set()
        wait_until(lambda: hit.snapshot().warning is None, what="the warning to clear")
        for live in (hit, spared):
            live.stop()
            live.join(5)
            assert_store_matches(flaky, live)  # the missed chunks were written: no holes
        continued = manager.continue_run(hit.run_id, session=[hit.token])  # so the stored run can be continued
        continued.stop()
        continued.join(5)
    finally:
        manager.stop_all()
        flaky.close()


def test_the_page_shows_a_failed_and_an_unsaved_run_and_keeps_working(tmp_path, monkeypatch):
    db = tmp_path / "runs.sqlite"
    monkeypatch.setenv("RLINF_DB", str(db))
    at = AppTest.from_file(APP, default_timeout=60)
    at.run()
    at.text_input(key="seeds").set_value("1")
    at.text_input(key="episodes").set_value("5000")
    at.select_slider(key="speed").set_value(100)
    at.button(key="start").click().run()
    assert not at.exception and not at.error
    from ui import state

    mgr = state.manager()
    try:
        lives = [mgr.get(i) for i in at.query_params["run"]]
        q_run = next(r for r in lives if r.run_id.startswith("q-"))
        soft_run = next(r for r in lives if r.run_id.startswith("soft-"))
        wait_until(lambda: q_run.snapshot().episodes_done > 0 and soft_run.snapshot().episodes_done > 0)
        q_run.edit_cell(CellEdit(ABOVE_START, "reward", -1.7e308))
        db.unlink()  # the store file removed under the running server
        wait_until(lambda: q_run.snapshot().status == "error" and soft_run.snapshot().warning, what="fault")
        progress = soft_run.snapshot().episodes_done
        at.run()
        assert not at.exception
        assert any("failed: DivergenceError" in e.value for e in at.error)
        warnings = [w.value for w in at.warning]
        assert any("not saved to the run store" in w and "removed" in w for w in warnings), warnings
        wait_until(lambda: soft_run.snapshot().episodes_done > progress + 10, what="training on")
        at.run()
        assert not at.exception and soft_run.snapshot().status == "running"
    finally:
        mgr.stop_all()


# ------------------------------------------------------------- the store file removed / read-only
def test_store_file_removed_while_running(manager, store):
    lives = [manager.start(TrainConfig(**LONG), throttle=200) for _ in range(2)]
    wait_until(lambda: all(store.get_run(r.run_id).episodes_done > 10 for r in lives))
    store.path.unlink()
    wait_until(lambda: all(r.snapshot().warning for r in lives), what="warnings")
    late = manager.start(TrainConfig(**LONG), throttle=200)  # starts anyway, in memory only
    for live in lives + [late]:
        warning = live.snapshot().warning
        assert warning.startswith(f"not saved to the run store: run store {store.path} was removed")
        assert "\n" not in warning
    saved = {r.run_id: store.get_run(r.run_id).episodes_done for r in lives}  # the open file reads on
    saved[late.run_id] = 0
    wait_until(lambda: all(r.snapshot().episodes_done > saved[r.run_id] + 20 for r in lives + [late]))
    for live in lives + [late]:
        live.stop()
        live.join(5)
        snap = live.snapshot()
        assert snap.status == "stopped" and np.isfinite(snap.q).all()
    for live in lives:  # what was saved before the removal is intact and matches the run
        rows = stored_rows(store, live.run_id)
        n = saved[live.run_id]
        assert len(rows["seed"]) == n
        np.testing.assert_array_equal(rows["return"], live.snapshot().history.returns[0, :n])


CHILD_READ_ONLY = """
    import json, os, sys, time
    from rlinf.core.config import TrainConfig
    from rlinf.live import RunManager
    from rlinf.store.runstore import RunStore
    db = sys.argv[1]
    store = RunStore(db)
    manager = RunManager(store=store)
    config = TrainConfig(episodes=1_000_000)
    before = manager.start(config, throttle=200)
    while store.get_run(before.run_id).episodes_done < 10:
        time.sleep(0.02)
    os.chmod(db, 0o444)
    try:
        open(db, "a").close()
        sys.exit(77)  # permission bits are not enforced here: nothing to test
    except PermissionError:
        pass
    after = manager.start(config, throttle=200)  # its worker's new connection is read-only
    while after.snapshot().warning is None or after.snapshot().episodes_done < 20:
        time.sleep(0.02)
    before_done = before.snapshot().episodes_done
    while before.snapshot().episodes_done < before_done + 10:
        time.sleep(0.02)
    manager.stop_all()
    out = {r.run_id: dict(n=r.snapshot().history.n, warning=r.snapshot().warning, status=r.snapshot().status,
                          returns=r.snapshot().history.returns[0].tolist()) for r in (before, after)}
    print(json.dumps(dict(before=before.run_id, after=after.run_id, runs=out)))
"""


def test_store_made_read_only_while_running(tmp_path):
    db = tmp_path / "runs.sqlite"
    proc = run_unprivileged(CHILD_READ_ONLY, str(db), env={**os.environ, "PYTHONPATH": str(ROOT)})
    out = json.loads(proc.stdout)
    before, after = out["runs"][out["before"]], out["runs"][out["after"]]
    assert after["status"] == "stopped" and after["n"] >= 20  # trained on, in memory
    assert after["warning"].startswith(f"not saved to the run store: run store {db} is read-only")
    assert before["status"] == "stopped" and before["warning"] is None  # its open file kept saving
    db.chmod(0o644)
    with RunStore(db) as reopened:
        assert reopened.mark_interrupted() == [out["after"]]  # its final status could not be saved
        rows = reopened.episodes([out["before"]])
        assert len(rows["seed"]) == before["n"] == reopened.get_run(out["before"]).episodes_done
        np.testing.assert_array_equal(rows["return"], before["returns"][: before["n"]])
        assert reopened.get_run(out["after"]).episodes_done == 0


# ------------------------------------------------------------------------------------ idle timeout
def test_idle_runs_stop_themselves_paused_or_not_keeping_what_they_learned(store):
    baseline = threading.active_count()
    manager = RunManager(idle_timeout=0.4, store=store)
    try:
        running = manager.start(TrainConfig(**LONG), throttle=100)
        paused = manager.start(TrainConfig(**LONG), throttle=100)
        watched = manager.start(TrainConfig(**LONG), throttle=100)
        wait_until(lambda: paused.snapshot().episodes_done > 0)
        paused.pause()
        deadline = time.monotonic() + 15
        while (running.alive or paused.alive) and time.monotonic() < deadline:
            watched.snapshot()  # somebody keeps looking at this one
            time.sleep(0.05)
        for live in (running, paused):
            snap = live.snapshot()
            assert not live.alive and snap.status == "stopped"
            assert snap.warning.startswith("stopped: nobody looked at this run for a while")
            assert snap.history.n > 0 and np.isfinite(snap.q).all()
            assert_store_matches(store, live)
        assert watched.snapshot().status == "running" and watched.snapshot().warning is None
        watched.stop()
        threads_back_to(baseline)
    finally:
        manager.stop_all()


# --------------------------------------------------------------------------------------- bad input
BAD_STARTS = {
    "alpha 0": (TrainConfig(alpha=0.0), ConfigError, "alpha must be in (0, 1]"),
    "beta nan": (
        TrainConfig(algo="soft", beta=float("nan")),
        ConfigError,
        "beta must be a finite number in [0.001, 10000]",
    ),
    "unknown algo": (TrainConfig(algo="ppo"), ConfigError, "unknown algo 'ppo'"),
    "unknown env": (TrainConfig(env="NoSuchEnv-v0"), EnvError, "NoSuchEnv-v0"),
    "env without P": (TrainConfig(env="CartPole-v1"), EnvError, "CartPole-v1"),
    "start cell edit": (TrainConfig(edits=(CellEdit(36, "wall"),)), ValueError, "is the start"),
}


def test_bad_input_to_start_starts_nothing_and_leaves_other_runs_alone(manager, store):
    other = manager.start(TrainConfig(**LONG), throttle=100)
    threads = threading.active_count()
    for config, error, words in BAD_STARTS.values():
        with pytest.raises(error) as err:
            manager.start(config)
        assert words in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match="already in use"):
        manager.start(TrainConfig(**LONG), run_id=other.run_id)
    store.create_run("stored", TrainConfig().to_dict())
    with pytest.raises(ValueError, match="'stored' already exists"):
        manager.start(TrainConfig(**LONG), run_id="stored")  # it would write into that stored run
    assert manager.runs() == [other] and threading.active_count() == threads
    assert [r.run_id for r in store.list_runs()] == [other.run_id, "stored"]
    assert store.get_run("stored").episodes_done == 0
    assert other.snapshot().status == "running" and other.snapshot().warning is None


def test_bad_changes_are_refused_and_change_nothing(manager):
    live = manager.start(TrainConfig(algo="soft", **LONG), throttle=100)
    before = live.snapshot()
    bad_params = [
        (dict(gamma=0.5), "cannot change 'gamma'"),
        (dict(alpha="fast"), "alpha must be a number"),
        (dict(beta=None), "beta must be a number"),
        (dict(epsilon=True), "epsilon must be a number"),
        (dict(alpha=0.0), "alpha must be in (0, 1]"),
        (dict(beta=float("inf")), "beta must be a finite number in [0.001, 10000], got inf"),
        (dict(beta=1e6), "beta must be in [0.001, 10000], got 1e+06"),
        (dict(epsilon=1.5), "must be in [0, 1]"),
        (dict(beta=2.0, alpha=-1.0), "alpha must be in (0, 1]"),  # all or nothing
    ]
    for values, words in bad_params:
        with pytest.raises(ValueError) as err:
            live.set_params(**values)
        assert words in str(err.value) and "\n" not in str(err.value)
    for edit, words in [
        (CellEdit(999, "wall"), "not a cell"),
        (CellEdit(36, "cliff"), "is the start"),
        ("wall at 5", "CellEdit"),
    ]:
        with pytest.raises(ValueError, match=words):
            live.edit_cell(edit)
    with pytest.raises(ValueError, match="edit kind must be one of"):
        CellEdit(5, "lava")
    wait_until(lambda: live.snapshot().episodes_done > before.episodes_done + 5)
    snap = live.snapshot()
    assert snap.status == "running" and snap.events == () and snap.world_rev == 0
    assert snap.hyper == before.hyper
    live.stop()
    live.join(5)
    with pytest.raises(ValueError, match="is stopped: only a running or paused run takes changes"):
        live.set_params(beta=2.0)
    with pytest.raises(ValueError, match="is stopped"):
        live.edit_cell(CellEdit(5, "wall"))


def test_conflicting_edits_at_once_never_break_the_run(manager):
    """A wall and a reward on one cell from two tabs at once: a reward on a wall is refused,
    so the second edit must be checked after the first, never both against the old world."""
    for attempt in range(6):
        live = manager.start(TrainConfig(**LONG), throttle=100)
        barrier = threading.Barrier(2)
        refused: list[str] = []

        def edit(e: CellEdit) -> None:
            barrier.wait()
            try:
                live.edit_cell(e)
            except ValueError as exc:
                refused.append(str(exc))

        edits = [CellEdit(30, "wall"), CellEdit(30, "reward", -5.0)][:: 1 if attempt % 2 else -1]
        threads = [threading.Thread(target=edit, args=(e,)) for e in edits]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        rev = live.snapshot().world_rev
        wait_until(lambda: live.snapshot().world_rev == 2 - len(refused) or live.snapshot().status == "error")
        assert live.snapshot().status == "running", live.snapshot().error
        assert all("is a wall" in r for r in refused) and rev <= 2
        live.stop()


def test_edits_queued_while_paused_each_say_the_revision_they_will_have(manager):
    live = manager.start(TrainConfig(**LONG), throttle=100)
    wait_until(lambda: live.snapshot().episodes_done > 2)
    live.pause()
    wait_until(lambda: live.snapshot().status == "paused")
    assert [live.edit_cell(CellEdit(cell, "wall")) for cell in (5, 6)] == [1, 2]
    live.resume()
    wait_until(lambda: live.snapshot().world_rev == 2)
    assert live.edit_cell(CellEdit(7, "wall")) == 3
    wait_until(lambda: live.snapshot().world_rev == 3)
    live.stop()
    live.join(5)
    assert [e.param for e in live.snapshot().events] == ["edit", "edit", "edit"]


def test_a_beta_tweak_rescales_the_soft_q_table_so_its_reward_units_are_kept(manager):
    """Soft Q holds β·reward units: after β 10 → 20 every entry not updated since is exactly twice
    what it was (Q/β unchanged), so pictures and exact checks read one scale, not two. ε is low and
    β only grows, so the episodes after the change keep to a short path and leave most learned
    states alone however many of them train before the pause lands (a loaded machine: several)."""
    live = manager.start(TrainConfig(algo="soft", beta=10.0, seeds=2, eps_start=0.05, eps_end=0.05, **LONG))
    wait_until(lambda: live.snapshot().episodes_done > 300)  # short episodes: some states left alone
    live.pause()
    wait_until(lambda: live.snapshot().status == "paused")
    live.set_throttle(1.0)  # one episode a chunk from now
    before = live.snapshot()
    live.set_params(beta=20.0)
    live.resume()
    wait_until(lambda: live.snapshot().events and live.snapshot().episodes_done > before.episodes_done)
    live.pause()
    wait_until(lambda: live.snapshot().status == "paused")
    after = live.snapshot()
    live.stop()
    assert before.visits.shape == before.q.shape[:2]  # visits per (seed, state): a row is updated from its state
    still = (after.visits == before.visits) & (before.visits > 0)  # learned before, not updated since
    assert still.sum() > 3 and np.any(before.q[still] != 0) and np.any(after.visits != before.visits)
    np.testing.assert_array_equal(after.q[still], before.q[still] * (20.0 / 10.0))
    assert after.hyper.beta == 20.0 and [e.param for e in after.events] == ["beta"]


def test_a_paused_run_is_paused_in_the_store_and_interrupted_after_a_restart(tmp_path):
    """The Run library reads the store: a paused run said 'running' there."""
    from rlinf.store.runstore import RunStore

    store = RunStore(tmp_path / "runs.sqlite")
    mgr = RunManager(store=store)
    live = mgr.start(TrainConfig(**LONG), run_id="nap", throttle=100)
    wait_until(lambda: store.get_run("nap").episodes_done > 0)
    live.pause()
    wait_until(lambda: store.get_run("nap").status == "paused")
    live.resume()
    wait_until(lambda: store.get_run("nap").status == "running")
    live.pause()
    wait_until(lambda: store.get_run("nap").status == "paused")
    live.stop()
    live.join(10)
    assert store.get_run("nap").status == "stopped"
    store.close()
