"""SAC against TD3 on the multi-goal world, trained in a background thread chunk by chunk for the
dashboard: after each chunk (``chunk`` vector steps of every learner) the worker publishes a
read-only :class:`PairSnapshot` (return curves, rollouts from the start, Q at the probe states), so
a page draws progress; a β change waits for the next chunk boundary and is recorded there.

The run holds a training slot of the dashboard's run manager (anything with ``revoked`` and
``release()``, :class:`rlinf.live.Slot`) and gives it back however it ends. It stops when asked
(:meth:`PairRun.stop`, seen at the next chunk, a fraction of a second), when the slot is revoked
(the server shuts down), or when nobody has asked for a snapshot for ``idle_timeout`` seconds
(its tab closed: the page's one-second refresh stopped asking). A chunk cannot be interrupted
mid-way, nor can the first compile (seconds, once per shape and process).
"""

from __future__ import annotations

import atexit
import math
import threading
import time
import weakref
from dataclasses import dataclass, field
from typing import Protocol

import jax
import numpy as np

from rlinf.core.config import ConfigError
from rlinf.deep import learners
from rlinf.deep.pair_programs import Programs, Shape, all_programs, with_alpha

ALGOS = ("sac", "td3")
"""The soft learner and its hard twin: the same networks, budget and replay (rlinf.deep.continuous)."""
ROLLOUT_KEY = 7_000_003
BETA_RANGE = (1e-3, 1e3)
IDLE_TIMEOUT_S = 15.0
EXIT_WAIT_S = 10.0
"""At interpreter exit each run still training is stopped and waited for this long: a thread
left inside a compiled XLA program while Python finalises aborts the process."""
_LIVE: weakref.WeakSet[PairRun] = weakref.WeakSet()


class Held(Protocol):
    """A training slot: ``revoked`` when the server shuts down; ``release()`` gives it back."""

    token: str
    revoked: bool

    def release(self) -> None: ...


@dataclass(frozen=True)
class PairSettings:
    seeds: int = 2
    """Seeds per learner, trained as one vmapped program (the band is over them)."""
    steps: int = 16_000
    """Env steps per seed (over its envs), the budget of ``rlinf deep goals``."""
    beta: float = learners.DEFAULT_BETA
    """SAC's reward scale; its entropy weight is α = 1/β. TD3 has none."""
    chunk: int = 25
    """Vector steps per chunk: a snapshot (and a chance to stop or change β) after each."""
    num_envs: int = 8
    hidden: tuple[int, ...] = (64, 64)
    batch_size: int = 128
    learning_starts: int = 1_000
    """Env steps of uniform random actions before the first update."""
    rollouts: int = 16
    """Episodes per seed rolled out from the start after each chunk (the drawn trajectories)."""
    idle_timeout: float = IDLE_TIMEOUT_S
    """The run stops itself when no snapshot was asked for this long."""

    def validate(self) -> PairSettings:
        """self, or ConfigError (one line) for a value the page must refuse."""
        _whole("seeds", self.seeds, 1, 8)
        _whole("env steps per seed", self.steps, 1_000, 500_000)
        _whole("vector steps per chunk", self.chunk, 1, 1_000)
        _whole("rollouts per seed", self.rollouts, 1, 64)
        check_beta(self.beta)
        return self

    def shape(self, algo: str) -> Shape:
        return Shape(algo, self.seeds, self.chunk, self.num_envs, self.hidden, self.batch_size,
                     self.learning_starts, self.rollouts)  # fmt: skip

    @property
    def chunks(self) -> int:
        return max(1, math.ceil(self.steps / (self.chunk * self.num_envs)))


def _whole(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be a whole number in [{lo:,}, {hi:,}], got {value}")


def check_beta(beta: object) -> float:
    """β as a float, or ConfigError (one line) unless it is a finite number in BETA_RANGE."""
    lo, hi = BETA_RANGE
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not lo <= beta <= hi:
        raise ConfigError(f"β must be a number in [{lo:g}, {hi:g}], got {beta}")
    return float(beta)


@dataclass(frozen=True)
class LearnerView:
    """One learner after the latest chunk."""

    algo: str
    steps: np.ndarray
    """int[chunks]: env steps per seed at the end of each chunk."""
    returns: np.ndarray
    """float[chunks, seeds]: mean return of the episodes each seed finished in each chunk (NaN: none)."""
    episodes: int
    """Training episodes finished so far, all seeds."""
    paths: np.ndarray
    """float[seeds, rollouts, 31, 2]: the latest rollouts from the start (frozen after they end)."""
    goals: np.ndarray
    """int[seeds, rollouts]: the goal each rollout reached (−1: none)."""
    q: np.ndarray
    """float[probes, a_y, a_x]: seed 0's min-of-twins Q(s, a) at each probe state."""
    samples: np.ndarray
    """float[probes, k, 2]: seed 0's actions at each probe state (SAC: samples; TD3: its one action)."""


@dataclass(frozen=True)
class BetaEvent:
    step: int
    """Env steps per seed when the new β took effect (the start of the chunk that used it first)."""
    beta: float


@dataclass(frozen=True)
class PairSnapshot:
    settings: PairSettings
    status: str
    """compiling, running, done, stopped (asked, revoked or unwatched) or error."""
    chunks_done: int
    learners: tuple[LearnerView, ...]
    events: tuple[BetaEvent, ...]
    beta: float
    """β in force (or waiting for the next chunk: ``pending``)."""
    pending: float | None
    compile_s: float | None
    """Seconds from Start to the end of the first chunk (compiles included), once known."""
    error: str | None = None
    why_stopped: str | None = None

    @property
    def running(self) -> bool:
        return self.status in ("compiling", "running")


@dataclass
class _Curve:
    steps: list[int] = field(default_factory=list)
    returns: list[np.ndarray] = field(default_factory=list)
    episodes: int = 0
    partial: np.ndarray | None = None
    """float[seeds, envs]: the return so far of each env's unfinished episode."""

    def add(self, step: int, reward: np.ndarray, done: np.ndarray) -> None:
        """Fold a chunk's log (arrays [seed, iteration, env]) into per-seed mean episode returns."""
        seeds, iterations, envs = reward.shape
        running = np.zeros((seeds, envs)) if self.partial is None else self.partial
        sums, counts = np.zeros(seeds), np.zeros(seeds)
        for t in range(iterations):
            running = running + reward[:, t]
            ended = done[:, t]
            sums += np.where(ended, running, 0.0).sum(axis=1)
            counts += ended.sum(axis=1)
            running = np.where(ended, 0.0, running)
        self.partial = running
        self.episodes += int(counts.sum())
        self.steps.append(step)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.returns.append(np.where(counts > 0, sums / np.maximum(counts, 1), np.nan))


class PairRun:
    """Start with :meth:`start`; read with :meth:`snapshot`; :meth:`set_beta`, :meth:`stop`."""

    def __init__(self, settings: PairSettings, held: Held) -> None:
        self.settings = settings.validate()
        self._held = held
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._why: str | None = None
        self._pending: float | None = None
        self._seen = time.monotonic()
        self._started = time.monotonic()
        self._snap = PairSnapshot(settings, "compiling", 0, (), (), settings.beta, None, None)
        self._thread = threading.Thread(target=self._main, name="rlinf-deep-pair", daemon=True)

    def start(self) -> PairRun:
        _LIVE.add(self)
        self._thread.start()
        return self

    def snapshot(self) -> PairSnapshot:
        """The latest published state; asking counts as watching (see ``idle_timeout``)."""
        with self._lock:
            self._seen = time.monotonic()
            return self._snap

    def set_beta(self, beta: float) -> None:
        """SAC's β from the next chunk on (ConfigError for a value out of range; ignored once ended)."""
        beta = check_beta(beta)
        with self._lock:
            self._pending = beta
            self._snap = _replace(self._snap, pending=beta)

    def stop(self, why: str = "stopped") -> None:
        self._why = self._why or why
        self._stop.set()

    def join(self, timeout: float | None = None) -> bool:
        self._thread.join(timeout)
        return not self._thread.is_alive()

    @property
    def slot_token(self) -> str:
        """The capability of the slot it holds (the manager counts it in its session's share)."""
        return self._held.token

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _should_stop(self) -> bool:
        if self._held.revoked:
            self.stop("the server is shutting down")
        with self._lock:
            if time.monotonic() - self._seen > self.settings.idle_timeout:
                self.stop(f"nobody watched it for {self.settings.idle_timeout:g} s (its tab closed)")
        return self._stop.is_set()

    def _main(self) -> None:
        try:
            self._train()
        except Exception as exc:  # published, not raised: the page shows it in one line
            self._publish(status="error", error=f"{type(exc).__name__}: {exc}".splitlines()[0])
        finally:
            self._held.release()

    def _train(self) -> None:
        s = self.settings
        progs = dict(zip(ALGOS, all_programs([s.shape(algo) for algo in ALGOS])))
        keys = jax.vmap(jax.random.key)(np.arange(s.seeds, dtype=np.uint32))
        carries = {algo: with_alpha(p.init(keys), s.beta) for algo, p in progs.items()}
        curves = {algo: _Curve() for algo in ALGOS}
        views: dict[str, LearnerView] = {}
        beta, events = s.beta, []
        per_chunk = s.chunk * s.num_envs
        for n in range(s.chunks):
            if self._should_stop():
                self._publish(status="stopped", why_stopped=self._why)
                return
            with self._lock:
                new, self._pending = self._pending, None
            if new is not None and new != beta:
                beta = new
                events.append(BetaEvent(n * per_chunk, beta))
                carries["sac"] = with_alpha(carries["sac"], beta)
            for algo, p in progs.items():
                carries[algo], log = p.chunk(carries[algo])
                curves[algo].add((n + 1) * per_chunk, np.asarray(log.reward), np.asarray(log.done))
                views[algo] = _view(algo, p, carries[algo], curves[algo], n)
            self._publish(
                status="running", chunks_done=n + 1, learners=tuple(views[a] for a in ALGOS), events=tuple(events),
                beta=beta, first_chunk=True,
            )  # fmt: skip
        self._publish(status="done")

    def _publish(self, first_chunk: bool = False, **changes) -> None:
        with self._lock:
            if first_chunk and self._snap.compile_s is None:
                changes["compile_s"] = time.monotonic() - self._started
            if "beta" in changes:
                changes["pending"] = self._pending
            self._snap = _replace(self._snap, **changes)


def _view(algo: str, p: Programs, carry, curve: _Curve, n: int) -> LearnerView:
    goals, paths = p.roll(carry, jax.random.key(ROLLOUT_KEY + n))
    q, samples = p.probe(carry, jax.random.key(ROLLOUT_KEY - n))
    return LearnerView(
        algo, np.asarray(curve.steps), np.stack(curve.returns), curve.episodes, np.asarray(paths),
        np.asarray(goals), np.asarray(q), np.asarray(samples),
    )  # fmt: skip


def _replace(snap: PairSnapshot, **changes) -> PairSnapshot:
    return PairSnapshot(**{**snap.__dict__, **changes})


@atexit.register
def _stop_all() -> None:
    runs = list(_LIVE)
    for run in runs:
        run.stop("the process is ending")
    for run in runs:
        run.join(EXIT_WAIT_S)
