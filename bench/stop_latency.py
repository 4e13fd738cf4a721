"""How quickly Stop takes effect on a live run (the figures tests/test_faults.py no longer times):

    .venv/bin/python -m bench.stop_latency

Three cases on a private run store: Stop in the middle of long chunks (soft Q at β = 1, 10 seeds,
the first chunk sized by guess and later ones adapted), Stop after a β change makes episodes long
inside a chunk sized for short ones, and Stop during a throttled run's idle wait. Prints each
latency (``stop()`` returning, and ``stop()`` to the thread's end) beside its target.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.store.runstore import RunStore

ENDLESS = dict(episodes=1_000_000)


def _wait(predicate, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("the run did not get there")
        time.sleep(0.01)


def _stop(live) -> tuple[float, float]:
    """Seconds until ``stop()`` returns and until the run's thread has ended."""
    t0 = time.perf_counter()
    live.stop()
    returned = time.perf_counter() - t0
    live.join(60)
    return returned, time.perf_counter() - t0


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    with tempfile.TemporaryDirectory(prefix="rlinf-stop-") as tmp, RunStore(Path(tmp) / "runs.sqlite") as store:
        manager = RunManager(max_active=8, store=store)
        print(f"stop latency, ms (load average {os.getloadavg()[0]:.2f})")
        for delay in (0.0, 0.03, 0.15, 0.4):
            live = manager.start(TrainConfig(algo="soft", beta=1.0, seeds=10, **ENDLESS))
            time.sleep(delay)
            returned, ended = _stop(live)
            print(
                f"  long chunks, stop after {delay:.2f} s: returns {1e3 * returned:.1f}, thread ends {1e3 * ended:.1f}"
            )
        live = manager.start(TrainConfig(algo="soft", beta=10.0, seeds=10, **ENDLESS))
        _wait(lambda: live.snapshot().episodes_done > 3000)
        t0 = time.perf_counter()
        live.set_params(beta=1.0)
        _wait(lambda: live.snapshot().events)
        applied = time.perf_counter() - t0
        time.sleep(0.3)
        _, ended = _stop(live)
        print(f"  beta 10 -> 1 inside a chunk: tweak applied {1e3 * applied:.1f}, stop to thread end {1e3 * ended:.1f}")
        live = manager.start(TrainConfig(**ENDLESS), throttle=1.0)
        _wait(lambda: live.snapshot().episodes_done >= 1)
        _, ended = _stop(live)
        print(f"  a throttled run's idle wait: stop to thread end {1e3 * ended:.1f}")
        print("targets: stop() returns < 50 ms; the thread ends < 1000 ms (median < 250); a tweak applies < 1000 ms")
        manager.stop_all()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
