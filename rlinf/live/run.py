"""One run trained in a background thread, chunk by chunk: pause, stop, tweak, edit."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np

from rlinf.core import warmup
from rlinf.core.blocks import train_blocks
from rlinf.core.config import tweak_fields
from rlinf.core.envs import CellEdit
from rlinf.core.errors import BadValue
from rlinf.core.events import Event
from rlinf.core.labels import default_label, run_label
from rlinf.core.training import TrainingRun, build_mdp
from rlinf.live.timing import (
    ACTIVE,
    BUSY_RUNS,
    CHUNK_SECONDS,
    FIRST_SECOND_CHUNK_SECONDS,
    IDLE_WARNING,
    ONE_CORE_BELOW_S,
    RELEASED_WARNING,
    THROTTLE_CHUNK_SECONDS,
    TWEAKABLE,
)
from rlinf.live.views import RunHost, Snapshot, TweakResult, _check_tweak, _new_token, _said


class LiveRun:
    """One run and the thread that trains it."""

    def __init__(
        self, run: TrainingRun, label: str, manager: RunHost, throttle: float | None = None, owner: str | None = None
    ):
        self.run_id = run.run_id
        self.owner = owner
        """The browser whose run this is (its identity, ui.identity), None for a CLI run or a
        session without one; it controls the run as the token's holder does."""
        self.palette_index: int | None = None
        """The colour its owner's page draws it in (an index into the run palette): a page that
        views the run uses it too where it is free there."""
        self.address: str | None = None
        """The client address that started or continued it (its share, RunManager.max_per_address)."""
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

    def stop(self, warning: str | None = None) -> None:
        """Ask the run to stop (saying ``warning`` as why, if given); it ends within about a
        thousand steps (returns at once)."""
        with self._lock:
            if warning is not None:
                self.warning = warning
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
                raise BadValue(f"cannot change {name!r} on a running run: only {', '.join(TWEAKABLE)}")
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise BadValue(f"{name} must be a number, got {value!r}")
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
            raise BadValue(f"run {self.run_id!r} is {state}: only a running or paused run takes changes")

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
            raise BadValue(f"that run is {before.status}: there is no next chunk to apply a change to")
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


def _process_ending(exc: Exception) -> bool:
    """Whether ``exc`` is the kernel's thread pool refusing work: rlinf never shuts it down, the
    interpreter does as the process ends (before any atexit handler runs). The chunk refused
    then left no trace in the run's record, so the run is interrupted, not failed."""
    return isinstance(exc, RuntimeError) and str(exc).startswith("cannot schedule new futures")
