"""How quickly Stop takes effect on a live run (the figures tests/live/test_faults.py no longer times),
and how soon a page's job stops once its tab closes:

    .venv/bin/python -m bench.stop_latency [--page-trials 5]

Three cases on a private run store: Stop in the middle of long chunks (soft Q at β = 1, 10 seeds,
the first chunk sized by guess and later ones adapted), Stop after a β change makes episodes long
inside a chunk sized for short ones, and Stop during a throttled run's idle wait. Prints each
latency (``stop()`` returning, and ``stop()`` to the thread's end) beside its target. Then the
Fine-tuning page in a real server and chromium: a 200,000-episode fine-tuning started, its tab
closed two seconds in, and the time until the server's CPU (/proc, 0.1 s windows) is idle.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from playwright.sync_api import expect, sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS
from harness.server import Server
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


TICKS = os.sysconf("SC_CLK_TCK")
WINDOW_S = 0.1


def _cpu(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def _idle_after(pid: int, t0: float, timeout: float = 30.0) -> float:
    """Seconds from ``t0`` to the start of the first two windows in a row in which the server used
    at most one clock tick of CPU."""
    calm, last = 0, _cpu(pid)
    while time.monotonic() - t0 < timeout:
        time.sleep(WINDOW_S)
        now = _cpu(pid)
        calm, last = (calm + 1 if now - last <= 1.0 / TICKS else 0), now
        if calm == 2:
            return time.monotonic() - t0 - 2 * WINDOW_S
    raise TimeoutError("the server did not go idle")


def page_job_stops(trials: int) -> list[float]:
    """Seconds from closing the Fine-tuning page's tab, mid fine-tuning, to an idle server, per trial."""
    out = []
    with tempfile.TemporaryDirectory(prefix="rlinf-stop-page-") as tmp, sync_playwright() as p:
        server = Server(Path(tmp) / "runs.sqlite").start()
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            for _ in range(trials):
                context = browser.new_context(viewport={"width": 1400, "height": 1800})
                page = context.new_page()
                page.set_default_timeout(60_000)
                page.goto(f"{server.url}/finetune")
                expect(page.get_by_role("heading", name="Fine-tuning pretrained policies")).to_be_visible(
                    timeout=60_000
                )
                field = page.get_by_role("spinbutton", name="Fine-tuning episodes", exact=True)
                field.fill("200000")
                field.press("Enter")
                time.sleep(1.0)
                page.get_by_role("button", name="2 · Fine-tune on the variant").click()
                expect(page.get_by_test_id("stProgress").filter(has_text="fine-tuning")).to_be_visible(timeout=60_000)
                time.sleep(2.0)
                t0 = time.monotonic()
                context.close()
                out.append(_idle_after(server.proc.pid, t0))
        finally:
            browser.close()
            server.stop()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--page-trials", type=int, default=5, help="tabs closed mid fine-tuning (0: none)")
    args = parser.parse_args()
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
    if args.page_trials > 0:
        load = os.getloadavg()[0]
        stops = page_job_stops(args.page_trials)
        print(
            f"fine-tuning page, tab closed mid fine-tuning -> server idle, ms (load average {load:.2f} -> "
            f"{os.getloadavg()[0]:.2f}): median {1e3 * statistics.median(stops):.0f}, max {1e3 * max(stops):.0f} "
            f"({', '.join(f'{1e3 * x:.0f}' for x in stops)}); target < 1000"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
