"""Runs trained in background threads, for the dashboard: start, pause, stop, tweak, edit.

A :class:`RunManager` (one per process; the app keeps it in ``st.cache_resource``) owns the
runs. Each :class:`LiveRun` trains in its own thread, chunk by chunk; parameter changes and
world edits queue up and apply from the next chunk. Readers never wait for the kernel: after
each chunk the worker publishes under a lock, and :meth:`LiveRun.snapshot` returns views of
the filled part of the history (columns below ``n`` are never written again) plus copies of Q.

Nothing runs for ever unseen: the manager caps concurrent runs, and a run nobody has
snapshotted for ``idle_timeout`` seconds stops itself, keeping what it learned.
"""

from __future__ import annotations

import json
import secrets
import threading
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from rlinf.algorithms import AgentState, Hyper, train_chunk
from rlinf.config import TrainConfig
from rlinf.envs import CellEdit
from rlinf.history import History
from rlinf.library import restore_run
from rlinf.mdp import TabularMDP
from rlinf.training import Run, build_world, episode_table, q_table

ACTIVE = ("running", "paused")
"""Statuses that hold a worker thread."""
CHUNK_SECONDS = 0.04
"""Target kernel time per chunk: Stop and tweaks take effect within about this long."""
TWEAKABLE = ("alpha", "beta", "epsilon")


class CapacityError(RuntimeError):
    """The server-wide cap on concurrent runs is reached."""


@dataclass(frozen=True)
class Snapshot:
    """A consistent, read-only view of a run for drawing (safe to hold on any thread)."""

    run_id: str
    label: str
    config: TrainConfig
    status: str
    error: str | None
    warning: str | None
    hyper: Hyper
    history: History
    q: np.ndarray
    visits: np.ndarray
    mdp: TabularMDP
    events: tuple[dict, ...]
    world_rev: int
    steps_per_s: float

    @property
    def episodes_done(self) -> int:
        return self.history.n

    def episode_table(self) -> dict[str, np.ndarray]:
        """The run so far in the episodes-CSV contract."""
        return episode_table(self.run_id, self.config, self.hyper.gamma, self.history)

    def q_table(self) -> dict[str, np.ndarray]:
        """The latest Q-tables in the Q-table-CSV contract."""
        return q_table(self.run_id, self.config, self.q, self.mdp)


class LiveRun:
    """One run and the thread that trains it."""

    def __init__(self, run: Run, label: str, manager: "RunManager", throttle: float | None = None):
        self.run_id = run.run_id
        self.label = label
        self._run = run
        self._manager = manager
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: dict[str, float] = {}
        self._edits: list[CellEdit] = []
        self._stop = False
        self._paused = False
        self.status = "running"
        self.error: str | None = None
        self.warning: str | None = None
        self.throttle = throttle
        self.last_seen = time.monotonic()
        self._rate = 0.0
        self._publish()
        self._thread = threading.Thread(target=self._work, name=f"rlinf-run-{self.run_id}", daemon=True)

    # -- control (any thread) --
    def start(self) -> None:
        self._thread.start()

    def pause(self) -> None:
        with self._lock:
            if self.status == "running":
                self._paused, self.status = True, "paused"

    def resume(self) -> None:
        with self._lock:
            if self.status == "paused":
                self._paused, self.status = False, "running"
                self._wake.notify_all()

    def stop(self) -> None:
        with self._lock:
            self._stop = True
            self._wake.notify_all()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def set_params(self, **values: float) -> None:
        """Queue α, β or ε (constant from then on) for the next chunk; validated now."""
        for name, value in values.items():
            if name not in TWEAKABLE:
                raise ValueError(f"cannot change {name!r} on a running run: only {', '.join(TWEAKABLE)}")
        probe = self._run.config
        if "alpha" in values:
            probe = probe.with_(alpha=values["alpha"])
        if "beta" in values:
            probe = probe.with_(beta=values["beta"])
        if "epsilon" in values:
            probe = probe.with_(eps_start=values["epsilon"], eps_end=values["epsilon"])
        probe.validate()
        with self._lock:
            self._pending.update({k: float(v) for k, v in values.items()})

    def edit_cell(self, edit: CellEdit) -> None:
        """Queue a world edit; checked now by building the edited world once."""
        build_world(self._run.config.with_(edits=self._run.config.edits + tuple(self._edits) + (edit,)))
        with self._lock:
            self._edits.append(edit)

    def set_throttle(self, episodes_per_s: float | None) -> None:
        self.throttle = episodes_per_s if episodes_per_s and episodes_per_s > 0 else None

    def snapshot(self) -> Snapshot:
        """The latest published state; also marks the run as looked at."""
        self.last_seen = time.monotonic()
        with self._lock:
            return replace(self._published, status=self.status, error=self.error, warning=self.warning)

    # -- worker thread --
    def _publish(self) -> None:
        """Called with the lock held (or before the thread starts)."""
        run = self._run
        history = History.__new__(History)
        history.n = run.history.n
        for name in ("returns", "lengths", "truncated", "entropy"):
            setattr(history, name, getattr(run.history, name)[:, : history.n])
        for name in ("epsilon", "alpha", "beta", "world_rev"):
            setattr(history, name, getattr(run.history, name)[: history.n])
        self._published = Snapshot(
            run_id=run.run_id, label=self.label, config=run.config, status=self.status,
            error=self.error, warning=self.warning, hyper=run.hyper, history=history,
            q=run.state.q.copy(), visits=run.state.visits.copy(), mdp=run.mdp,
            events=tuple(run.events), world_rev=run.world_rev, steps_per_s=self._rate,
        )  # fmt: skip

    def _apply_pending(self) -> None:
        """Fold queued tweaks and edits into the run (lock held)."""
        run = self._run
        episode = run.episodes_done
        if self._pending:
            changes = {}
            for name, value in self._pending.items():
                if name == "epsilon":
                    changes.update(eps_start=value, eps_end=value)
                else:
                    changes[name] = value
                run.events.append({"episode": episode, "param": name, "value": value})
            run.hyper = replace(run.hyper, **changes)
            self._pending.clear()
        if self._edits:
            edits = run.config.edits + tuple(self._edits)
            run.mdp = build_world(run.config.with_(edits=edits))
            run.config = run.config.with_(edits=edits)
            for edit in self._edits:
                run.world_rev += 1
                run.events.append({"episode": episode, "param": "edit", "value": json.dumps(asdict(edit))})
            self._edits.clear()

    def _work(self) -> None:
        run = self._run
        target = run.config.episodes
        seconds_per_episode = 1e-3  # first chunk small: the first call may load the kernel
        saved_events = len(run.events)
        try:
            while True:
                with self._lock:
                    while self._paused and not self._stop:
                        self._wake.wait(0.5)
                    if self._stop or run.episodes_done >= target:
                        break
                    if self._manager.is_idle(self):
                        self.warning = "stopped: nobody looked at this run for a while"
                        break
                    self._apply_pending()
                    hyper, mdp, state = run.hyper, run.mdp, run.state
                if self.throttle:
                    n = max(1, round(self.throttle * 0.1))
                else:
                    n = int(np.clip(CHUNK_SECONDS / seconds_per_episode, 1, 1000))
                n = min(n, target - run.episodes_done)
                t0 = time.perf_counter()
                chunk = train_chunk(mdp, state, hyper, n)
                elapsed = time.perf_counter() - t0
                seconds_per_episode = max(elapsed / n, 1e-6)
                with self._lock:
                    run.history.append(chunk, hyper, run.world_rev)
                    self._rate = chunk.steps / max(elapsed, 1e-9)
                    self._publish()
                new_events = run.events[saved_events:]
                saved_events = len(run.events)
                self._manager.save_chunk(self, run, chunk.episode0, new_events)
                if self.throttle:
                    time.sleep(max(0.0, n / self.throttle - elapsed))
            with self._lock:
                self.status = "done" if run.episodes_done >= target else "stopped"
                self._publish()
        except Exception as exc:  # a failing run shows its error and takes nothing else down
            with self._lock:
                self.status, self.error = "error", f"{type(exc).__name__}: {exc}"
                self._publish()
        self._manager.save_status(self)


class RunManager:
    """Process-wide owner of live runs, with a cap and an idle timeout; optionally persisted."""

    def __init__(self, *, max_active: int = 8, idle_timeout: float = 600.0, store=None):
        self.max_active = max_active
        self.idle_timeout = idle_timeout
        self.store = store
        self._runs: dict[str, LiveRun] = {}
        self._lock = threading.Lock()

    def start(self, config: TrainConfig, *, label: str = "", run_id: str | None = None,
              throttle: float | None = None) -> LiveRun:  # fmt: skip
        """Validate, build and start a run; CapacityError when the cap is reached."""
        config.validate()
        with self._lock:
            active = sum(r.status in ACTIVE for r in self._runs.values())
            if active >= self.max_active:
                raise CapacityError(
                    f"{active} runs are already training (this server's cap is {self.max_active}): "
                    "stop or wait for one, then start again"
                )
        run = Run.start(config, run_id or f"{config.default_run_id()}-{secrets.token_hex(3)}")
        live = LiveRun(run, label or _default_label(config), self, throttle)
        if self.store is not None:
            self._store_call(live, self.store.create_run, run.run_id, config.to_dict(), label=live.label)
        with self._lock:
            self._runs[live.run_id] = live
        live.start()
        return live

    def continue_run(self, run_id: str) -> LiveRun:
        """Train a stored interrupted or stopped run to its end, appending to the same stored run.

        It resumes from its last saved chunk (Q, RNG, visits, tweaks, world edits), so a run
        continued without tweaks makes exactly the rows it would have made uninterrupted.
        """
        if self.store is None:
            raise ValueError("runs can only be continued from a run store, and none is open")
        with self._lock:
            running = self._runs.get(run_id)
            if running is not None and running.alive:
                raise ValueError(f"run {run_id!r} is already training here")
            active = sum(r.status in ACTIVE for r in self._runs.values())
            if active >= self.max_active:
                raise CapacityError(f"{active} runs are already training (this server's cap is "
                                    f"{self.max_active}): stop or wait for one, then continue")  # fmt: skip
            run = restore_run(self.store, run_id)
            label = self.store.get_run(run_id).label or _default_label(run.config)
            live = LiveRun(run, label, self)
            self.store.set_status(run_id, "running")
            self._runs[run_id] = live
        live.start()
        return live

    def get(self, run_id: str) -> LiveRun | None:
        with self._lock:
            return self._runs.get(run_id)

    def runs(self) -> list[LiveRun]:
        with self._lock:
            return list(self._runs.values())

    def active(self) -> list[LiveRun]:
        return [r for r in self.runs() if r.status in ACTIVE]

    def remove(self, run_id: str) -> None:
        """Stop a run and forget it (its stored record stays)."""
        with self._lock:
            live = self._runs.pop(run_id, None)
        if live is not None:
            live.stop()

    def stop_all(self, timeout: float = 5.0) -> None:
        for live in self.runs():
            live.stop()
        for live in self.runs():
            live.join(timeout)

    def is_idle(self, live: LiveRun) -> bool:
        return time.monotonic() - live.last_seen > self.idle_timeout

    # -- persistence (called from worker threads) --
    def save_chunk(self, live: LiveRun, run: Run, episode0: int, events: list[dict]) -> None:
        if self.store is None:
            return
        rows = run.history.rows(run.config.seed_list, episode0)
        rows["gamma"] = np.full(len(rows["seed"]), run.hyper.gamma)
        if not run.config.uses_beta:
            rows["beta"] = np.full(len(rows["seed"]), np.nan)
        self._store_call(
            live, self.store.append_chunk, run.run_id, rows, q=run.state.q, rng=run.state.rng,
            visits=run.state.visits, episodes_done=run.episodes_done, events=events,
        )  # fmt: skip

    def save_status(self, live: LiveRun) -> None:
        if self.store is not None:
            self._store_call(live, self.store.set_status, live.run_id, live.status, live.error)

    def _store_call(self, live: LiveRun, fn, *args, **kwargs) -> None:
        """A failing store must not stop training: the run keeps going and says it is unsaved."""
        try:
            fn(*args, **kwargs)
        except Exception as exc:  # StoreError, or anything sqlite raised
            live.warning = f"not saved to the run store: {exc}"


def _default_label(config: TrainConfig) -> str:
    names = {"q": "Q-learning", "sarsa": "SARSA", "expected_sarsa": "Expected SARSA", "soft": "Soft Q"}
    beta = f" β={config.beta:g}" if config.uses_beta else ""
    return f"{names[config.algo]}{beta}"


def warm_up() -> None:
    """Load the compiled kernel once, so the first run a user starts streams at once."""
    config = TrainConfig(episodes=1)
    run = Run.start(config)
    train_chunk(run.mdp, AgentState.fresh(run.mdp, [0]), run.hyper, 1)
