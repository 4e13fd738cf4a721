"""Runs trained in background threads, for the dashboard: start, pause, stop, tweak, edit.

A :class:`RunManager` (one per process; the app keeps it in ``st.cache_resource``) owns the
runs. Each :class:`LiveRun` trains in its own thread, chunk by chunk. Stop, pause, parameter
changes and world edits cancel the chunk in flight (the kernel notices within about a thousand
steps; a cancelled chunk leaves no trace, so results never depend on it) and apply at once.
Readers never wait for the kernel: after each chunk the worker publishes under a lock, and
:meth:`LiveRun.snapshot` returns views of the filled part of the history (columns below ``n``
are never written again) plus copies of Q.

Nothing runs for ever unseen: the manager caps concurrent runs (running and paused runs hold a
thread, so both count; a run asked to stop frees its slot at once), and a run nobody has
snapshotted for ``idle_timeout`` seconds, paused or not, stops itself, keeping what it learned.

A failing run store never stops training: the run says it is unsaved, and the next chunk that
can be saved writes everything missed, so the store never has holes.

Ownership: every run has an unguessable capability, :attr:`LiveRun.token`, that only the caller
of :meth:`RunManager.start` / :meth:`RunManager.continue_run` receives; control through the
manager (:meth:`RunManager.control`, :meth:`RunManager.remove`) needs it, and a session's share
of the cap (``max_per_session``) is counted by the tokens it presents. Long jobs that train
in-line (β sweeps, fine-tuning) hold a :class:`Slot` so they count against both caps too.

Shutdown: when the process ends (Ctrl-C or SIGTERM of the server), every run stops at a chunk
boundary, is saved and is marked ``interrupted``, so it can be continued after a restart.
"""

from __future__ import annotations

import atexit
import hmac
import secrets
import threading
import time
import weakref
from collections.abc import Collection
from dataclasses import dataclass, replace

import numpy as np

from rlinf.core import warmup
from rlinf.core.algorithms import Hyper
from rlinf.core.blocks import train_blocks
from rlinf.core.config import RANGES, TWEAK_FIELDS, ConfigError, TrainConfig, check_beta, tweak_fields
from rlinf.core.envs import CellEdit
from rlinf.core.events import Event
from rlinf.core.history import History
from rlinf.core.ids import check_run_id
from rlinf.core.labels import PARAM_SYMBOLS, default_label, run_label
from rlinf.core.mdp import TabularMDP
from rlinf.core.training import TrainingRun, build_mdp, episode_table, q_table
from rlinf.store import browsers
from rlinf.store.resume import CONTINUABLE, restore_run
from rlinf.store.runstore import owner_alive

ACTIVE = ("running", "paused")
"""Statuses that hold a worker thread."""
THROTTLE_CHUNK_SECONDS = 0.5
"""A throttled run trains this many seconds' worth of episodes per chunk: fine enough for a
curve redrawn every second, coarse enough that 60 throttled runs do not spend the GIL on
hundreds of tiny chunks a second."""
FIRST_SECOND_CHUNK_SECONDS = 0.1
"""For its first second a throttled run trains a tenth of a second's worth per chunk: the curve a
Start draws then moves at the page's first refresh, not up to half a second later."""
BUSY_RUNS = 30
"""With more runs than this training on the server, throttled chunks grow in proportion (up to
twice as long): the page then refreshes every 1.5-2.5 s anyway, and each chunk is a store
transaction and some Python under the one GIL that every viewer's refresh needs."""
CHUNK_SECONDS = 0.04
"""Target kernel time per chunk: progress is published about this often."""
ONE_CORE_BELOW_S = 0.02
"""A chunk expected to take less time than this trains on the run's own thread: handing its
seeds to the core pool costs more (thread hand-offs under the GIL, with a class's 60 runs
training) than the second core saves."""
STORE_RETRY_SECONDS = 5.0
"""After a failed store write, wait this long before trying again (catching up is not free)."""
TWEAKABLE = tuple(TWEAK_FIELDS)
IDLE_WARNING = "stopped: nobody looked at this run for a while (what it learned is kept)"
RELEASED_WARNING = (
    "stopped: nobody looked at this run (its tab was closed?) and another session needed its slot "
    "(what it learned is kept)"
)
RELEASE_AFTER_S = 120.0
"""A run nobody has looked at for this long (an open tab looks every second, a hidden one at
least once a minute) gives its slot to another session that asks for one, long before the idle
timeout stops it anyway."""
WATCHED_S = 5.0
"""A run looked at within this many seconds has an open tab: no timeout will free its slot."""
UNSAVED = "not saved to the run store: "
"""How the warning of a run whose store writes fail begins (cleared once a write catches up)."""


SHUTDOWN_TIMEOUT_S = 10.0
"""How long the process waits at exit for runs to save their last chunk."""


class CapacityError(RuntimeError):
    """The server-wide cap on concurrent runs, or this session's share of it, is reached."""


class NotOwnerError(PermissionError):
    """A control request for a run without its capability: the run is read-only to the caller."""


def _new_token() -> str:
    return secrets.token_urlsafe(18)


class Slot:
    """A training slot held by work that is not a LiveRun (a β sweep, a fine-tuning): counted
    against the server cap and its session's share until released."""

    def __init__(self, manager: RunManager, what: str) -> None:
        self.token = _new_token()
        """The slot's capability: counts towards the share of the session that holds it."""
        self.what = what
        self._manager = manager
        self.revoked = False
        """The server is shutting down: the work should stop at its next check (ui.jobs sets
        the job's cancel flag then)."""

    def release(self) -> None:
        self._manager._release(self)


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
    events: tuple[Event, ...]
    world_rev: int
    steps_per_s: float | None
    """Agent-steps per second of kernel time, None until a chunk after the first (which may
    include loading the compiled kernel) has been timed."""
    stopping: bool = False
    """Stop was asked for and the run has not ended yet (it ends within about a thousand steps)."""

    @property
    def episodes_done(self) -> int:
        return self.history.n

    @property
    def q_mean(self) -> np.ndarray:
        """The Q-table averaged over seeds (what the pictures and the exact check draw)."""
        return self.q.mean(axis=0)

    @property
    def visits_total(self) -> np.ndarray:
        """State visits summed over seeds."""
        return self.visits.sum(axis=0)

    def episode_table(self) -> dict[str, np.ndarray]:
        """The run so far in the episodes-CSV contract."""
        return episode_table(self.run_id, self.config, self.hyper.gamma, self.history)

    def q_table(self) -> dict[str, np.ndarray]:
        """The latest Q-tables in the Q-table-CSV contract."""
        return q_table(self.run_id, self.config, self.q, self.mdp)


@dataclass(frozen=True)
class TweakResult:
    """What :meth:`LiveRun.apply_tweak` sent, in words the page shows as they are."""

    sent: dict[str, float | None]
    """Each value that differed from the run's and was sent ("speed": episodes/s, None for max)."""
    message: str
    events_before: int
    """The run's events when the tweak was sent: if a stop comes first, none are added."""
    awaits_chunk: bool
    """β, ε or α was sent: it takes effect (as an event) at the run's next chunk."""

    @property
    def said(self) -> str:
        return _said(self.sent)


def _said(values: dict[str, float | None]) -> str:
    """'β → 10, speed → max': each value named as the tweak panel's field is."""
    return ", ".join(f"{PARAM_SYMBOLS.get(n, n)} → {'max' if v is None else format(v, 'g')}" for n, v in values.items())


def _check_tweak(name: str, value: float) -> None:
    """ConfigError (one line, the value named as its field is) for a tweak out of its range."""
    if name == "beta":
        check_beta(value, "β")
    elif not (0 < value <= 1 if name == "alpha" else 0 <= value <= 1):
        raise ConfigError(f"{PARAM_SYMBOLS[name]} must be in {RANGES[name]}, got {value:g}")


class LiveRun:
    """One run and the thread that trains it."""

    def __init__(
        self, run: TrainingRun, label: str, manager: RunManager, throttle: float | None = None, owner: str | None = None
    ):
        self.run_id = run.run_id
        self.owner = owner
        """The browser whose run this is (its identity, ui.identity), None for a CLI run or a
        session without one; it controls the run as the token's holder does."""
        self.custom_label = label
        """The name the user gave the run ('' for none): labels add what changed since."""
        self.config0 = run.config
        """The config the run started from (later world edits are events, not config)."""
        self._run = run
        self._manager = manager
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: dict[str, float] = {}
        self._edits: list[CellEdit] = []
        self._edit_lock = threading.Lock()  # serialises edit_cell: each edit is checked after the last
        self._cancel = np.zeros(1, dtype=np.uint8)  # set: the kernel drops the chunk in flight
        self._stop = False
        self._interrupted = False  # stopped by the process ending: the run ends "interrupted"
        self._paused = False
        self.token = _new_token()
        """The run's capability (see the module docstring); never derive it from the run id."""
        self.status = "running"
        self.error: str | None = None
        self.warning: str | None = None
        self.throttle = throttle
        self.last_seen = time.monotonic()
        self._rate: float | None = None
        self._timed_chunks = 0
        self.in_store = False
        """The run store has this run (created, or continued from it)."""
        self.saved_episodes = 0
        """Episodes (and, below, events) already in the run store."""
        self.saved_events = len(run.events)
        self.unsaved = False
        """The last store write failed: ``warning`` says why, until a write catches up."""
        self.store_retry_at = 0.0
        self._publish()
        self._thread = threading.Thread(target=self._work, name=f"rlinf-run-{self.run_id}", daemon=True)

    # -- control (any thread) --
    def start(self) -> None:
        self._thread.start()

    def pause(self) -> None:
        with self._lock:
            if self.status == "running":
                self._paused, self.status = True, "paused"
                self._interrupt()

    def resume(self) -> None:
        with self._lock:
            if self.status == "paused":
                self._paused, self.status = False, "running"
                self._wake.notify_all()

    def stop(self) -> None:
        """Ask the run to stop; it ends within about a thousand steps (returns at once)."""
        with self._lock:
            self._stop = True
            self._interrupt()

    def release(self) -> None:
        """Stop because another session needs the slot and nobody watches this run."""
        with self._lock:
            self.warning = RELEASED_WARNING
            self._stop = True
            self._interrupt()

    def interrupt(self) -> None:
        """Stop at once as if the process were killed: the run ends ``interrupted`` (continuable)."""
        with self._lock:
            self._stop = self._interrupted = True
            self._interrupt()

    @property
    def stopping(self) -> bool:
        """Stop was asked for (the thread may still be finishing its last milliseconds)."""
        return self._stop

    def _interrupt(self) -> None:
        """Cancel the chunk in flight and end a throttle wait (lock held)."""
        self._cancel[0] = 1
        self._wake.notify_all()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def set_params(self, **values: float) -> None:
        """Change α, β or ε (constant from then on) from the episode in progress; validated now."""
        for name, value in values.items():
            if name not in TWEAKABLE:
                raise ValueError(f"cannot change {name!r} on a running run: only {', '.join(TWEAKABLE)}")
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"{name} must be a number, got {value!r}")
        self._require_active()
        self._run.config.with_(**tweak_fields(values)).validate()
        with self._lock:
            self._pending.update({k: float(v) for k, v in values.items()})
            self._interrupt()

    def edit_cell(self, edit: CellEdit) -> int:
        """Change a cell of the world from the episode in progress; checked now by building the
        edited world once (after every edit accepted before it). Returns the world revision the
        edit will have (edits queued while the run is paused each take the next one)."""
        self._require_active()
        with self._edit_lock:
            with self._lock:  # the worker moves queued edits into the config: read both at once
                edits = self._run.config.edits + tuple(self._edits) + (edit,)
            build_mdp(self._run.config.with_(edits=edits))
            with self._lock:
                self._edits.append(edit)
                self._interrupt()
                return self._run.world_rev + len(self._edits)

    def _require_active(self) -> None:
        if self.status not in ACTIVE or self._stop:
            state = "stopping" if self.status in ACTIVE else self.status
            raise ValueError(f"run {self.run_id!r} is {state}: only a running or paused run takes changes")

    def rename(self, label: str) -> None:
        """Give the run a new custom label ('' for the default), shown from the next snapshot on
        (a run library rename of a live run: the Train page must not keep the old name)."""
        with self._lock:
            self.custom_label = "" if label == default_label(self.config0) else label
            self._publish()

    def tweak_values(self) -> dict[str, float | None]:
        """β, ε (now, rounded as a field shows it), α and the speed (episodes/s, None: max) as they
        are now: what a tweak panel is filled with and what a tweak is compared to."""
        snap = self.snapshot()
        return {
            "beta": snap.hyper.beta,
            "epsilon": round(snap.hyper.epsilon(snap.episodes_done), 6),
            "alpha": snap.hyper.alpha,
            "speed": self.throttle,
        }

    def apply_tweak(self, values: dict[str, float | None]) -> TweakResult:
        """Send the values (β, ε, α, speed) that differ from the run's now, nothing else, and say
        what was sent; a given ε is always sent, since it also ends the schedule (the run's ε
        has decayed away from whatever a field was filled with). ValueError (one line) for a
        run that has ended or a value out of range, and then nothing is sent."""
        before, now = self.snapshot(), self.tweak_values()
        if before.status not in ACTIVE:
            raise ValueError(f"that run is {before.status}: there is no next chunk to apply a change to")
        sent = {n: v for n, v in values.items() if n == "epsilon" or v != now[n]}
        changes = {n: float(v) for n, v in sent.items() if n != "speed"}
        for name, value in changes.items():
            _check_tweak(name, value)
        if changes:
            self.set_params(**changes)
        if "speed" in sent:
            self.set_throttle(sent["speed"])
        recorded = " the CSV records each β, ε or α change in its episode's row." if changes else ""
        if "beta" in changes and before.config.uses_beta and now["beta"] != changes["beta"]:
            factor = changes["beta"] / now["beta"]
            recorded += f" The soft Q-table is rescaled by {factor:g}: its values in reward units (Q/β) stay."
        paused = before.status == "paused"
        when = "when the run resumes" if paused else "from the next chunk"
        said = _said(sent) or "nothing (no value differs from the run now)"
        message = f"{'Queued' if paused else 'Applied'} {said} {when};{recorded}"
        return TweakResult(sent, message, events_before=len(before.events), awaits_chunk=bool(changes))

    def set_throttle(self, episodes_per_s: float | None) -> None:
        self.throttle = episodes_per_s if episodes_per_s and episodes_per_s > 0 else None

    def snapshot(self) -> Snapshot:
        """The latest published state; also marks the run as looked at."""
        self.last_seen = time.monotonic()
        with self._lock:
            return replace(
                self._published,
                status=self.status,
                error=self.error,
                warning=self.warning,
                stopping=self._stop and self.status in ACTIVE,
            )

    # -- worker thread --
    def _publish(self) -> None:
        """Called with the lock held (or before the thread starts)."""
        run = self._run
        history = run.history.view()
        self._published = Snapshot(
            run_id=run.run_id,
            label=run_label(self.config0, run.events, self.custom_label),
            config=run.config,
            status=self.status,
            error=self.error,
            warning=self.warning,
            hyper=run.hyper,
            history=history,
            q=run.state.q.copy(),
            visits=run.state.visits.copy(),
            mdp=run.mdp,
            events=tuple(run.events),
            world_rev=run.world_rev,
            steps_per_s=self._rate,
        )

    def _apply_pending(self) -> bool:
        """Fold queued tweaks and edits into the run and publish it (lock held); True if any."""
        run = self._run
        episode = run.episodes_done
        if not (self._pending or self._edits):
            return False
        if self._pending:
            changes = tweak_fields(self._pending)
            for name, value in self._pending.items():
                if name == "beta" and run.config.uses_beta and value != run.hyper.beta:
                    # A soft Q-table holds β·reward units: rescaled, its values in reward units
                    # (Q/β, what the pictures and the exact check read) are kept and the policy
                    # softmax(Q) takes the new temperature at once. Unscaled, old and new cells
                    # would mix two scales that no reading of the table could undo.
                    run.state.q *= value / run.hyper.beta
                run.events.append(Event.tweak(episode, name, value))
            run.hyper = replace(run.hyper, **changes)
            self._pending.clear()
        if self._edits:
            edits = run.config.edits + tuple(self._edits)
            run.mdp = build_mdp(run.config.with_(edits=edits))
            run.config = run.config.with_(edits=edits)
            for edit in self._edits:
                run.world_rev += 1
                run.events.append(Event.edit(episode, edit))
            self._edits.clear()
        self._publish()
        return True

    def _work(self) -> None:
        run = self._run
        target = run.config.episodes
        seconds_per_episode = 1e-3  # first chunk small: the first call may load the kernel
        warmup.wait()  # the server's start-up compiles it: wait for that rather than compile again
        started = time.monotonic()
        paused_saved = False  # the store (the Run library) says paused too; written off the lock
        try:
            while True:
                with self._lock:
                    waiting = self._paused and not self._stop and not self._manager.is_idle(self)
                    if waiting and paused_saved:
                        self._wake.wait(0.5)
                if waiting:
                    if not paused_saved:
                        self._manager.save_status(self)
                        paused_saved = True
                    continue
                if paused_saved:
                    paused_saved = False
                    if self.status == "running":  # resumed (a stop is saved when the run ends)
                        self._manager.save_status(self)
                with self._lock:
                    if self._stop or run.episodes_done >= target:
                        break
                    if self._manager.is_idle(self):
                        self.warning = IDLE_WARNING
                        break
                    if self._apply_pending():  # episode lengths may change: size the next chunk afresh
                        seconds_per_episode = max(seconds_per_episode, 1e-3)
                    self._cancel[0] = 0
                    hyper, mdp, state = run.hyper, run.mdp, run.state
                if self.throttle:
                    stretch = min(2.0, max(1.0, len(self._manager.active()) / BUSY_RUNS))
                    seconds = THROTTLE_CHUNK_SECONDS * stretch
                    if time.monotonic() - started < 1.0:
                        seconds = FIRST_SECOND_CHUNK_SECONDS
                    n = max(1, round(self.throttle * seconds))
                else:
                    n = int(np.clip(CHUNK_SECONDS / seconds_per_episode, 1, 1000))
                n = min(n, target - run.episodes_done)
                t0 = time.perf_counter()
                # A throttled run whose chunk takes under a quarter of its time budget keeps up on one core.
                one_core = max(ONE_CORE_BELOW_S, n / self.throttle / 4 if self.throttle else 0.0)
                workers = 1 if n * seconds_per_episode < one_core else None
                chunk = train_blocks(mdp, state, hyper, n, self._cancel, workers=workers)  # bit for bit either way
                elapsed = time.perf_counter() - t0
                if chunk is None:  # cancelled: nothing changed; see why at the top of the loop
                    continue
                seconds_per_episode = max(elapsed / n, 1e-6)
                with self._lock:
                    run.history.append(chunk, hyper, run.world_rev)
                    self._timed_chunks += 1
                    if self._timed_chunks > 1:  # the first may have loaded the compiled kernel
                        self._rate = chunk.steps / max(elapsed, 1e-9)
                    self._publish()
                self._manager.save_chunk(self)
                if self.throttle:
                    with self._lock:
                        self._wake.wait_for(lambda: self._cancel[0], max(0.0, n / self.throttle - elapsed))
            with self._lock:
                ended = "interrupted" if self._interrupted else "stopped"
                self.status = "done" if run.episodes_done >= target else ended
                self._publish()
        except Exception as exc:  # a failing run shows its error and takes nothing else down
            with self._lock:
                if self._interrupted or _process_ending(exc):  # the chunk left no trace: keep the run
                    self.status = "interrupted"
                else:
                    self.status, self.error = "error", f"{type(exc).__name__}: {exc}"
                self._publish()
        self._manager.save_chunk(self, final=True)
        self._manager.save_status(self)


class RunManager:
    """Process-wide owner of live runs, with a cap and an idle timeout; optionally persisted."""

    def __init__(
        self,
        *,
        max_active: int = 8,
        idle_timeout: float = 600.0,
        store=None,
        max_per_session: int | None = None,
        release_after: float = RELEASE_AFTER_S,
    ):
        self.max_active = max_active
        self.max_per_session = max_per_session
        """A session's share of ``max_active`` (None: no share, only the server cap)."""
        self.idle_timeout = idle_timeout
        self.release_after = min(release_after, idle_timeout)
        """A run unseen this long gives its slot to another session asking for one (RELEASE_AFTER_S)."""
        self.store = store
        self._runs: dict[str, LiveRun] = {}
        self._slots: dict[str, Slot] = {}
        self._lock = threading.Lock()
        self.closing = False
        """The process is ending: nothing new starts."""
        _MANAGERS.add(self)

    def start(
        self,
        config: TrainConfig,
        *,
        label: str = "",
        run_id: str | None = None,
        throttle: float | None = None,
        session: Collection[str] = (),
        owner: str | None = None,
    ) -> LiveRun:
        """Validate, build and start a run of the browser ``owner``; CapacityError when the cap
        (or the share of the session holding the tokens ``session``) is reached, ValueError for a
        bad run id or one already in use (nothing is started then). The caller keeps the
        returned run's ``token``."""
        config.validate()
        if run_id is not None:
            check_run_id(run_id)
        with self._lock:  # fail fast, before building the world
            self._forget_idle()
            self._check_capacity("start again", session)
        run = TrainingRun.start(config, run_id or f"{config.default_run_id()}-{secrets.token_hex(3)}")
        live = LiveRun(run, label, self, throttle, owner)
        with self._lock:  # checked again and taken at once: concurrent starts cannot pass the cap
            self._check_capacity("start again", session)
            if run.run_id in self._runs:
                raise ValueError(f"run id {run.run_id!r} is already in use here; choose another")
            self._runs[live.run_id] = live
        if self.store is not None:
            try:
                self._store_call(live, self._create, live, reraise=ValueError)
            except ValueError:  # the id names a stored run: training would write into it
                with self._lock:
                    del self._runs[live.run_id]
                raise
        live.start()
        return live

    def _forget_idle(self) -> None:
        """Drop finished runs nobody has looked at for idle_timeout (lock held), so a server up
        for days does not keep every run in memory; with a store they stay in the run library."""
        if self.store is None:
            return
        for run_id, live in list(self._runs.items()):
            if not live.alive and self.is_idle(live):
                del self._runs[run_id]

    def free_slots(self, session: Collection[str] | None = None) -> int:
        """How many more runs may start now (for the session holding these tokens, if given),
        counting the slots of other sessions' runs nobody has looked at for ``release_after``."""
        with self._lock:
            free = self.max_active - self._holding() + len(self._unwatched(set(session or ())))
            if session is not None and self.max_per_session is not None:
                free = min(free, self.max_per_session - self._holding(set(session)))
            return max(0, free)

    def _unwatched(self, session: Collection[str]) -> list[LiveRun]:
        """Runs of other sessions holding a slot that nobody has looked at for ``release_after``,
        longest unseen first (lock held): their slots go to a session that asks."""
        now = time.monotonic()
        held = [r for r in self._runs.values() if r.status in ACTIVE and not r.stopping and r.token not in session]
        return sorted((r for r in held if now - r.last_seen > self.release_after), key=lambda r: r.last_seen)

    def next_free(self, session: Collection[str] = ()) -> str:
        """When a slot frees by itself, in words (for the session holding these tokens)."""
        with self._lock:
            return self._next_free(set(session))

    def _next_free(self, session: Collection[str]) -> str:
        """The run nobody has looked at longest gives its slot up ``release_after`` (another
        session's run) or ``idle_timeout`` (one's own) seconds after it was last seen; runs being
        watched free theirs only when they end (lock held)."""
        now = time.monotonic()
        waits = [
            (self.idle_timeout if r.token in session else self.release_after) - (now - r.last_seen)
            for r in self._runs.values()
            if r.status in ACTIVE and not r.stopping and now - r.last_seen > WATCHED_S
        ]
        if not waits:
            return "every run training now is being watched: a slot frees when one of them ends or is stopped"
        return (
            f"a slot frees in {max(0.0, min(waits)):.0f} s at the latest (a run nobody looks at gives its slot to "
            f"another session after {self.release_after:.0f} s and stops after {self.idle_timeout:.0f} s)"
        )

    def _holding(self, tokens: Collection[str] | None = None) -> int:
        """Training slots taken (lock held): runs running or paused and not asked to stop, and
        slots; only those whose token is in ``tokens`` if given."""
        runs = [r for r in self._runs.values() if r.status in ACTIVE and not r.stopping]
        taken = [r.token for r in runs] + list(self._slots)
        return len(taken) if tokens is None else sum(t in tokens for t in taken)

    def _check_capacity(self, then: str, session: Collection[str] = ()) -> None:
        """CapacityError if no slot is free, or the session's share is used up (lock held)."""
        if self.closing:
            raise CapacityError("the server is shutting down: nothing new can start")
        active = self._holding()
        if active >= self.max_active and (gone := self._unwatched(set(session))):
            gone[0].release()  # a closed tab's run: its slot is free at once
            active = self._holding()
        if active >= self.max_active:
            raise CapacityError(
                f"{active} runs are already training (this server's cap is "
                f"{self.max_active}): {self._next_free(set(session))}; stop or wait for one, then {then}"
            )
        share = self.max_per_session
        if share is not None and self._holding(set(session)) >= share:
            raise CapacityError(
                f"this session already trains {share} runs or jobs, its share of this "
                f"server's {self.max_active} slots: stop or wait for one, then {then}"
            )

    def take_slot(self, what: str, session: Collection[str] = ()) -> Slot:
        """A slot for in-line training work (``what`` says which, e.g. "β sweep"); CapacityError
        when none is free. Release it (``slot.release()``) when the work ends, however it ends."""
        with self._lock:
            self._check_capacity(f"run the {what}", session)
            slot = Slot(self, what)
            self._slots[slot.token] = slot
            return slot

    def _release(self, slot: Slot) -> None:
        with self._lock:
            self._slots.pop(slot.token, None)

    def owns(self, run_id: str, tokens: Collection[str]) -> bool:
        """Whether one of ``tokens`` is the capability of the live run ``run_id``."""
        live = self.get(run_id)
        return live is not None and any(hmac.compare_digest(live.token, t) for t in tokens if isinstance(t, str))

    def control(self, run_id: str, token: str) -> LiveRun:
        """The live run ``run_id`` for pause/resume/stop/set_params/edit_cell, given its token;
        NotOwnerError for a wrong token (the run is read-only then), KeyError if it is not live."""
        live = self.get(run_id)
        if live is None:
            raise KeyError(f"run {run_id!r} is not training in this server")
        if not self.owns(run_id, [token]):
            raise NotOwnerError(f"run {run_id!r} was started by another session: it is read-only here")
        return live

    def continue_run(
        self, run_id: str, *, session: Collection[str] = (), throttle: float | None = None, owner: str | None = None
    ) -> LiveRun:
        """Train a stored interrupted or stopped run to its end, appending to the same stored run,
        at ``throttle`` episodes/s (None: as fast as it goes).

        It resumes from its last saved chunk (Q, RNG, visits, tweaks, world edits), so a run
        continued without tweaks makes exactly the rows it would have made uninterrupted. A run
        this server still holds (stopped, not yet removed or forgotten) is continued only with its
        token in ``session``, and a run a browser lists on a live dashboard only by that browser
        (``owner``): NotOwnerError for anyone else, who would take it over; the `rlinf runs
        continue` of another process too. Once that browser removes it from its page, or the
        dashboard that listed it has stopped, anyone may continue it, and it becomes ``owner``'s.
        """
        if self.store is None:
            raise ValueError("runs can only be continued from a run store, and none is open")
        with self._lock:
            running = self._runs.get(run_id)
            if running is not None and running.alive:
                raise ValueError(f"run {run_id!r} is already training here")
            self._check_capacity("continue", session)
            run = restore_run(self.store, run_id)
            held = running is not None and not any(
                hmac.compare_digest(running.token, t) for t in session if isinstance(t, str)
            )
            record = self.store.get_run(run_id)
            if held or (running is None and self._listed_elsewhere(run_id, record.owner, owner)):
                raise NotOwnerError(
                    f"run {run_id!r} belongs to the session that started it: only it can continue the run "
                    "(it can be continued by anyone once that session removes it or the server restarts)"
                )
            stored = record.label
            if not self.store.claim(run_id, CONTINUABLE):  # another process continued it since it was read
                raise ValueError(f"run {run_id!r} is already being continued elsewhere; nothing was trained here")
            live = LiveRun(run, "" if stored == default_label(run.config) else stored, self, throttle, owner)
            live.in_store, live.saved_episodes = True, run.episodes_done
            if owner is not None:
                browsers.claim(self.store, run_id, owner)
            self._runs[run_id] = live
        live.start()
        return live

    def _listed_elsewhere(self, run_id: str, process: str | None, owner: str | None) -> bool:
        """Whether another browser than ``owner`` claims the stored run while the dashboard
        process that trained it last is alive (it lists the run: the run is that browser's)."""
        claimed = browsers.browser_of(self.store, run_id)
        return claimed is not None and claimed != owner and owner_alive(process)

    def owned_by(self, owner: str) -> list[LiveRun]:
        """The live runs of the browser ``owner``, oldest first."""
        return [r for r in self.runs() if r.owner == owner]

    def get(self, run_id: str) -> LiveRun | None:
        with self._lock:
            return self._runs.get(run_id)

    def runs(self) -> list[LiveRun]:
        with self._lock:
            return list(self._runs.values())

    def active(self) -> list[LiveRun]:
        """Runs running or paused (including any asked to stop that have not ended yet)."""
        return [r for r in self.runs() if r.status in ACTIVE]

    def remove(self, run_id: str, token: str) -> None:
        """Stop a run and forget it (its stored record stays); NotOwnerError without its token."""
        if self.get(run_id) is None:
            return
        self.control(run_id, token)
        with self._lock:
            live = self._runs.pop(run_id, None)
        if live is not None:
            live.stop()

    def stop_all(self, timeout: float = 5.0) -> None:
        for live in self.runs():
            live.stop()
        for live in self.runs():
            live.join(timeout)

    def shutdown(self, timeout: float = SHUTDOWN_TIMEOUT_S) -> None:
        """The process is ending: refuse new work, revoke slots, stop every run at a chunk
        boundary as ``interrupted`` (saved, continuable) and wait up to ``timeout`` for them."""
        with self._lock:
            self.closing = True
            for slot in self._slots.values():
                slot.revoked = True
        for live in self.runs():
            live.interrupt()
        deadline = time.monotonic() + timeout
        for live in self.runs():
            live.join(max(0.0, deadline - time.monotonic()))

    def is_idle(self, live: LiveRun) -> bool:
        return time.monotonic() - live.last_seen > self.idle_timeout

    # -- persistence (called from worker threads) --
    def save_chunk(self, live: LiveRun, *, final: bool = False) -> None:
        """Write the episodes and events not yet stored (several chunks after a failed write) with
        the latest state; after a failure, retry every STORE_RETRY_SECONDS, and at the end."""
        run = live._run
        if self.store is None or (live.in_store and live.saved_episodes >= run.episodes_done):
            return
        if live.unsaved and not final and time.monotonic() < live.store_retry_at:
            return
        created = live.in_store or self._store_call(live, self._create, live)
        if not (created and self._store_call(live, self._append, live)):
            live.store_retry_at = time.monotonic() + STORE_RETRY_SECONDS

    def save_status(self, live: LiveRun) -> None:
        if self.store is not None and live.in_store:
            self._store_call(live, self.store.set_status, live.run_id, live.status, live.error)

    def _create(self, live: LiveRun) -> None:
        self.store.create_run(
            live.run_id, live.config0.to_dict(), label=live.custom_label or default_label(live.config0)
        )
        live.in_store = True
        if live.owner is not None:
            browsers.claim(self.store, live.run_id, live.owner)

    def _append(self, live: LiveRun) -> None:
        """One transaction: the rows and events since the last successful write, the latest state."""
        run = live._run
        rows = run.episode_table(live.saved_episodes)  # the CSV's rows: γ filled, β NaN without one
        done, n_events = run.episodes_done, len(run.events)
        self.store.append_chunk(
            run.run_id,
            rows,
            q=run.state.q,
            rng=run.state.rng,
            visits=run.state.visits,
            episodes_done=done,
            events=run.events[live.saved_events :],
        )
        live.saved_episodes, live.saved_events = done, n_events

    def _store_call(self, live: LiveRun, fn, *args, reraise: type[Exception] | None = None, **kwargs) -> bool:
        """A failing store must not stop training: the run keeps going and says it is unsaved
        (until a later write succeeds). ``reraise``: errors of this type are the caller's."""
        try:
            fn(*args, **kwargs)
        except Exception as exc:  # StoreError, or anything sqlite raised
            if reraise is not None and isinstance(exc, reraise):
                raise
            live.unsaved, live.warning = True, f"{UNSAVED}{exc}"
            return False
        run = live._run
        caught_up = live.in_store and live.saved_episodes >= run.episodes_done and live.saved_events >= len(run.events)
        if live.unsaved and caught_up:  # any other call's success leaves rows unsaved
            live.unsaved = False
            if (live.warning or "").startswith(UNSAVED):
                live.warning = None
        return True


_MANAGERS: weakref.WeakSet[RunManager] = weakref.WeakSet()


def _process_ending(exc: Exception) -> bool:
    """Whether ``exc`` is the kernel's thread pool refusing work: rlinf never shuts it down, the
    interpreter does as the process ends (before any atexit handler runs). The chunk refused
    then left no trace in the run's record, so the run is interrupted, not failed."""
    return isinstance(exc, RuntimeError) and str(exc).startswith("cannot schedule new futures")


@atexit.register
def _shutdown_managers() -> None:
    """At exit (after Ctrl-C or SIGTERM of the server too), leave every live run interrupted."""
    shutdown_all()


def shutdown_all() -> None:
    """Leave every live run of this process interrupted (saved, continuable): the server calls
    it as it stops (uvicorn ends a SIGTERM by re-raising it, which skips atexit handlers)."""
    for manager in list(_MANAGERS):
        manager.shutdown()
