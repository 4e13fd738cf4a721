"""The deep multi-goal page's background trainer (rlinf.deep.pair_run) on the real run manager:
chunk by chunk it publishes growing curves and fresh rollouts, a β change reaches SAC's carry at
the next chunk and is recorded there, Stop ends it promptly, and it holds one of the manager's
slots (refused when the caps bind, given back when it ends). Real JAX programs, small shapes."""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rlinf.core.config import ConfigError
from rlinf.deep.pair_programs import programs, with_alpha
from rlinf.deep.pair_run import PairRun, PairSettings
from rlinf.live import CapacityError, RunManager

SMALL = PairSettings(seeds=2, steps=40_000, chunk=10, num_envs=4, hidden=(16, 16), batch_size=32,
                     learning_starts=200, rollouts=4)  # fmt: skip
"""Small nets and chunks so the test compiles and trains quickly; 1,000 chunks: it never ends by itself."""


@pytest.fixture
def manager():
    m = RunManager(max_active=2, idle_timeout=600.0, max_per_session=1, max_per_address=2)
    yield m
    m.stop_all()


def wait_for(run: PairRun, ok, timeout: float = 240.0):
    """Snapshots (asking keeps the run watched) until ``ok(snapshot)``; the last one."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        snap = run.snapshot()
        if ok(snap):
            return snap
        assert snap.status != "error", snap.error
        time.sleep(0.02)
    raise AssertionError(f"timed out at {run.snapshot().status}, chunk {run.snapshot().chunks_done}")


def test_chunks_publish_growing_curves_and_rollouts_and_beta_applies_at_the_next_chunk(manager):
    held = manager.take_slot("deep", session=["me"], address="10.0.0.1")
    assert manager.free_slots(["me", held.token], "10.0.0.1") == 0  # the session's one slot is this run's
    run = PairRun(SMALL, held).start()
    first = wait_for(run, lambda s: s.chunks_done >= 1)
    later = wait_for(run, lambda s: s.chunks_done >= first.chunks_done + 3)
    for a, b in zip(first.learners, later.learners):
        assert a.algo == b.algo and b.steps.size == later.chunks_done > a.steps.size
        assert b.steps[-1] == later.chunks_done * SMALL.chunk * SMALL.num_envs  # env steps per seed
        assert b.returns.shape == (later.chunks_done, SMALL.seeds) and b.episodes > a.episodes > 0
        # every finished episode's return: 30 steps at most, each paying at most 0 but +10 at a goal
        assert np.all(np.isnan(b.returns) | (b.returns <= 10.0))
        assert b.paths.shape == (SMALL.seeds, SMALL.rollouts, 31, 2) and b.goals.shape == (SMALL.seeds, SMALL.rollouts)
        assert np.all(np.abs(b.paths) <= 7.0) and np.all(np.abs(b.paths[:, :, 0]) < 1.0)  # from the start
        moved = np.abs(np.diff(b.paths, axis=2)).max()
        assert moved <= 1.0 + 1e-6  # |a| ≤ 1 per axis: the rollouts are real steps of the world
        assert b.q.shape == (3, 31, 31) and np.isfinite(b.q).all()
    assert later.compile_s is not None and later.compile_s > 0

    before = run.snapshot().chunks_done
    run.set_beta(1.0)
    assert run.snapshot().pending in (1.0, None)  # None only if a chunk already took it
    tweaked = wait_for(run, lambda s: s.events)
    (event,) = tweaked.events
    assert event.beta == 1.0 and tweaked.beta == 1.0 and tweaked.pending is None
    # recorded at the start of the first chunk that used it: a chunk boundary after the change was
    # asked for, and a chunk already published (an idle machine may publish several before we look)
    per_chunk = SMALL.chunk * SMALL.num_envs
    assert event.step % per_chunk == 0
    assert before * per_chunk <= event.step <= (tweaked.chunks_done - 1) * per_chunk

    with pytest.raises(ConfigError, match="β must be"):
        run.set_beta(0.0)
    assert run.snapshot().beta == 1.0  # a refused β changes nothing

    asked = time.monotonic()
    run.stop()
    assert run.join(timeout=5.0)
    assert time.monotonic() - asked < 3.0
    assert run.snapshot().status == "stopped"
    assert manager.free_slots(["me"], "10.0.0.1") == 1  # the slot was given back


def test_beta_reaches_the_soft_learners_carry():
    p = programs(SMALL.shape("sac"))
    carry = with_alpha(p.init(jax.vmap(jax.random.key)(np.arange(SMALL.seeds, dtype=np.uint32))), 4.0)
    np.testing.assert_allclose(np.exp(np.asarray(carry.log_alpha)), [0.25, 0.25], rtol=1e-6)
    carry, _ = p.chunk(carry)  # the update reads α from the carry: a chunk keeps it (α is not tuned)
    assert float(jnp.exp(carry.log_alpha[0])) == pytest.approx(0.25, rel=1e-6)


def test_a_run_is_refused_when_the_caps_bind_and_stops_when_unwatched(manager):
    held = manager.take_slot("deep", session=["me"], address="10.0.0.1")
    with pytest.raises(CapacityError):  # this session's share (one) is used
        manager.take_slot("deep", session=["me", held.token], address="10.0.0.1")
    other = manager.take_slot("deep", session=["you"], address="10.0.0.2")
    with pytest.raises(CapacityError):  # the server's two slots are used
        manager.take_slot("deep", session=["third"], address="10.0.0.3")
    other.release()
    unwatched = PairSettings(**{**SMALL.__dict__, "idle_timeout": 2.0})
    run = PairRun(unwatched, held).start()
    wait_for(run, lambda s: s.chunks_done >= 1)
    assert run.join(timeout=30.0)  # nobody asks for snapshots: it stops itself
    snap = run._snap
    assert snap.status == "stopped" and "nobody watched" in snap.why_stopped
    assert manager.free_slots(["me"], "10.0.0.1") == 1


@pytest.mark.parametrize(
    "bad, words",
    [({"seeds": 0}, "seeds"), ({"steps": 10}, "env steps"), ({"beta": math.inf}, "β"), ({"rollouts": 1.5}, "rollouts")],
)
def test_bad_settings_are_refused_in_one_line(bad, words):
    with pytest.raises(ConfigError, match=words) as info:
        PairSettings(**bad).validate()
    assert "\n" not in str(info.value)
