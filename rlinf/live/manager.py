"""The process-wide owner of live runs: caps, ownership, idle timeouts, shutdown."""

from __future__ import annotations

import atexit
import hmac
import secrets
import threading
import time
import weakref
from collections.abc import Collection

from rlinf.core.config import TrainConfig
from rlinf.core.errors import BadValue, NotFound
from rlinf.core.ids import IdError, check_run_id
from rlinf.core.labels import default_label
from rlinf.core.training import TrainingRun
from rlinf.live import stop_watch
from rlinf.live.run import LiveRun
from rlinf.live.timing import ACTIVE, RELEASE_AFTER_S, SHUTDOWN_TIMEOUT_S, STORE_RETRY_SECONDS, UNSAVED, WATCHED_S
from rlinf.live.views import CapacityError, NotOwnerError, Slot
from rlinf.store import browsers
from rlinf.store.resume import CONTINUABLE, restore_run
from rlinf.store.runstore import owner_alive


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
        max_per_address: int | None = None,
    ):
        self.max_active = max_active
        self.max_per_session = max_per_session
        """A session's share of ``max_active`` (None: no share, only the server cap)."""
        self.max_per_address = max_per_address
        """One client address's share of ``max_active``, whatever identities it shows (None: no
        such share). Identities cost nothing to mint; an address does."""
        self.idle_timeout = idle_timeout
        self.release_after = min(release_after, idle_timeout)
        """A run unseen this long gives its slot to another session asking for one (RELEASE_AFTER_S)."""
        self.store = store
        self._runs: dict[str, LiveRun] = {}
        self._slots: dict[str, Slot] = {}
        self._lock = threading.Lock()
        self.closing = False
        """The process is ending: nothing new starts."""
        self._watch: threading.Thread | None = None
        """Honours ``rlinf runs stop`` while runs train (rlinf.live.stop_watch)."""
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
        address: str | None = None,
    ) -> LiveRun:
        """Validate, build and start a run of the browser ``owner`` at the client ``address``;
        CapacityError when the cap (or the share of the session holding the tokens ``session``,
        or of the address) is reached, ValueError for a bad run id or one already in use
        (nothing is started then). The caller keeps the returned run's ``token``."""
        config.validate()
        if run_id is not None:
            check_run_id(run_id)
        with self._lock:  # fail fast, before building the world
            self._forget_idle()
            self._check_capacity("start again", session, address)
        run = TrainingRun.start(config, run_id or f"{config.default_run_id()}-{secrets.token_hex(3)}")
        live = LiveRun(run, label, self, throttle, owner)
        live.address = address
        with self._lock:  # checked again and taken at once: concurrent starts cannot pass the cap
            self._check_capacity("start again", session, address)
            if run.run_id in self._runs:
                raise IdError(f"run id {run.run_id!r} is already in use here; choose another")
            self._runs[live.run_id] = live
        if self.store is not None:
            try:
                self._store_call(live, self._create, live, reraise=ValueError)
            except ValueError:  # the id names a stored run: training would write into it
                with self._lock:
                    del self._runs[live.run_id]
                raise
        live.start()
        self._watch_stops()
        return live

    def _watch_stops(self) -> None:
        """Make sure the watcher of the store's stop requests runs while runs train."""
        if self.store is None:
            return
        with self._lock:
            if self._watch is None:
                self._watch = stop_watch.watch(self)

    def keep_watching(self) -> bool:
        """Whether the stop watcher should go on (runs train); if not, it is forgotten at once,
        under the lock, so a start that comes next starts a new one."""
        with self._lock:
            if self.closing or not any(r.status in ACTIVE for r in self._runs.values()):
                self._watch = None
                return False
            return True

    def _forget_idle(self) -> None:
        """Drop finished runs nobody has looked at for idle_timeout (lock held), so a server up
        for days does not keep every run in memory; with a store they stay in the run library."""
        if self.store is None:
            return
        for run_id, live in list(self._runs.items()):
            if not live.alive and self.is_idle(live):
                del self._runs[run_id]

    def free_slots(self, session: Collection[str] | None = None, address: str | None = None) -> int:
        """How many more runs may start now (for the session holding these tokens, if given, at
        ``address``), counting the slots of other sessions' runs nobody has looked at for
        ``release_after``."""
        return self.free_and_why(session, address)[0]

    def free_and_why(self, session: Collection[str] | None = None, address: str | None = None) -> tuple[int, str]:
        """How many more runs may start now, and the cap that bounds that number, in words."""
        with self._lock:
            free = self.max_active - self._holding() + len(self._unwatched(set(session or ())))
            why = f"this server trains at most {self.max_active} at once; {self._next_free(set(session or ()))}"
            if session is not None and self.max_per_session is not None:
                mine = self.max_per_session - self._holding(set(session))
                if mine < free:
                    free, why = mine, f"a session trains at most {self.max_per_session} at once"
            if address is not None and self.max_per_address is not None:
                here = self.max_per_address - self._held_at(address)
                if here < free:
                    free, why = here, f"one address ({address}) trains at most {self.max_per_address} at once"
            return max(0, free), why

    def _held_at(self, address: str) -> int:
        """Training slots taken from the client ``address`` (lock held)."""
        runs = [r for r in self._runs.values() if r.status in ACTIVE and not r.stopping]
        return sum(r.address == address for r in runs) + sum(s.address == address for s in self._slots.values())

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

    def _check_capacity(self, then: str, session: Collection[str] = (), address: str | None = None) -> None:
        """CapacityError if no slot is free, or the session's or the address's share is used up
        (lock held); the message names the cap that binds."""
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
        per = self.max_per_address
        if address is not None and per is not None and self._held_at(address) >= per:
            raise CapacityError(
                f"your address ({address}) already trains {per} runs or jobs, one address's share of this "
                f"server's {self.max_active} slots, whichever browsers started them: stop or wait for one, then {then}"
            )

    def take_slot(self, what: str, session: Collection[str] = (), address: str | None = None) -> Slot:
        """A slot for in-line training work (``what`` says which, e.g. "β sweep"); CapacityError
        when none is free. Release it (``slot.release()``) when the work ends, however it ends."""
        with self._lock:
            self._check_capacity(f"run the {what}", session, address)
            slot = Slot(self, what, address)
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
            raise NotFound(f"run {run_id!r} is not training in this server")
        if not self.owns(run_id, [token]):
            raise NotOwnerError(f"run {run_id!r} was started by another session: it is read-only here")
        return live

    def continue_run(
        self,
        run_id: str,
        *,
        session: Collection[str] = (),
        throttle: float | None = None,
        owner: str | None = None,
        address: str | None = None,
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
            raise BadValue("runs can only be continued from a run store, and none is open")
        with self._lock:
            running = self._runs.get(run_id)
            if running is not None and running.alive:
                raise BadValue(f"run {run_id!r} is already training here")
            self._check_capacity("continue", session, address)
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
                raise BadValue(f"run {run_id!r} is already being continued elsewhere; nothing was trained here")
            live = LiveRun(run, "" if stored == default_label(run.config) else stored, self, throttle, owner)
            live.in_store, live.saved_episodes, live.address = True, run.episodes_done, address
            if owner is not None:
                browsers.claim(self.store, run_id, owner)
            self._runs[run_id] = live
        live.start()
        self._watch_stops()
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


@atexit.register
def _shutdown_managers() -> None:
    """At exit (after Ctrl-C or SIGTERM of the server too), leave every live run interrupted."""
    shutdown_all()


def shutdown_all() -> None:
    """Leave every live run of this process interrupted (saved, continuable): the server calls
    it as it stops (uvicorn ends a SIGTERM by re-raising it, which skips atexit handlers)."""
    for manager in list(_MANAGERS):
        manager.shutdown()
