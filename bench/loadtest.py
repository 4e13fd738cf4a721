"""Load test: N concurrent real browser sessions on one dashboard server, each training two runs.

    .venv/bin/python -m bench.loadtest --sessions 10 --duration 60

Starts its own `streamlit run app.py` on a free 127.0.0.1 port (run store in a temp dir,
RLINF_MAX_RUNS = 2N+2, RLINF_MAX_RUNS_PER_SESSION = 2), opens N Playwright pages in ONE headless
Debian chromium (each page its own browser context, so its own Streamlit session), and in each
presses Start with Q-learning and soft Q (the page's default pair), 3 seeds, the throttled speed
(20 episodes/s) and enough episodes to train for the whole measurement. Then, for ``--duration`` seconds, it measures:

- refresh latency seen by clients: the run lines ("running · episode n/N") and the curves are
  drawn by the live view's frame, which polls the live feed (GET /rlinf/feed, ui/live_feed.py)
  at the interval each answer names (1.0 s after the first brisk seconds, so 1.0 s is the
  ideal); inside every page a MutationObserver timestamps each change of the displayed episode
  counters, and the latency is the time between consecutive changes, pooled over pages. The
  same for the return chart (its last plotted episode changing) is reported too. With
  ``--clients ws`` the protocol clients poll the feed as the frame does and timestamp each
  answer (or new args) that changes the counters or the chart's last points;
- /_stcore/health latency, polled every 0.5 s by a side thread (p50/p95/max, failures);
- server RSS (VmRSS of the server and its children) and its thread count, from /proc, every 1 s;
- CPU: the server's, chromium's (with the Playwright driver) and the whole machine's (100% = a core);
- errors: any st.exception, st.error or connection-lost element in a page, failed health checks,
  tracebacks in the server log. After the window the tabs close (the runs keep training), then
  one at a time each session's URL is opened again (a reload: a new session with the ?run= ids)
  and must show both runs; Stop is pressed there; the store must hold every run started, with
  final status stopped/done, seeds x episodes rows, and the episodes the page showed.

Bounded: a watchdog ends everything after duration + 180 s + 30 s per session. Loopback only.
PASS needs, up to 10 sessions, p95 refresh <= 1.5 s and health p95 <= 0.5 s (above 10:
3 s and 1 s), no error and no lost run (issue 11). ``--app`` serves another copy of the
app (for experiments on the page's layout); the default is this repository's app.py.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import sync_playwright

from bench._harness import (
    CHROMIUM,
    CHROMIUM_ARGS,
    HealthPoller,
    ProcSampler,
    Session,
    change_gaps,
    check_store,
    cpu_seconds,
    machine_busy,
    pct,
    server_log_errors,
    tree_cpu_seconds,
)
from bench._wsclient import ProtoSession
from harness.server import ROOT, Server

P95_TARGET_S = 1.5
HEALTH_TARGET_S = 0.5
# Issue 11: up to 10 sessions p95 refresh <= 1.5 s and health p95 <= 0.5 s; above, 3 s and 1 s.


def parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sessions", type=int, default=10, help="concurrent browser sessions (1-50)")
    ap.add_argument("--duration", type=float, default=60, help="measurement window, seconds (5-1800)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per run")
    ap.add_argument("--episodes", type=int, default=100_000, help="episodes per run (throttled at 20/s)")
    ap.add_argument("--settle", type=float, default=5, help="seconds after the last Start before measuring")
    ap.add_argument(
        "--clients",
        choices=("browser", "ws"),
        default="browser",
        help="browser: Playwright pages (the default); ws: protocol clients that draw nothing",
    )
    ap.add_argument("--app", type=Path, default=ROOT / "app.py", help="the app to serve (default: this repo's)")
    ap.add_argument("--json", type=Path, help="also write the verdict's figures to this file (the CI guard reads it)")
    args = ap.parse_args()
    if not 1 <= args.sessions <= 50 or not 5 <= args.duration <= 1800:
        ap.error("--sessions must be 1-50 and --duration 5-1800 s")
    return args


def watchdog(seconds: float, server: Server) -> None:
    def fire() -> None:
        print(f"FAIL: load test did not finish within {seconds:.0f} s; stopping the server", flush=True)
        server.stop()
        os._exit(2)

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()


class BrowserClients:
    """N Playwright pages, each its own browser context (= Streamlit session)."""

    label = "Playwright pages in one headless chromium"

    def __init__(self, browser, url: str) -> None:
        self.browser, self.url, self.seats = browser, url, []

    def start(self, n: int, seeds: int, episodes: int) -> list[str]:
        for _ in range(n):  # open and fill every page first (cheap while nothing trains) ...
            s = Session.open(self.browser, self.url)
            s.prepare(seeds=seeds, episodes=episodes)
            self.seats.append(s)
        for s in self.seats:  # ... then a classroom presses Start at about the same time
            s.press_start()
        return [
            f"session {i}: Start made {len(new)} runs, not 2"
            for i, s in enumerate(self.seats)
            if len(new := s.wait_started()) != 2
        ]

    def finish(self) -> tuple[list[dict], int]:
        """The pages' records and how many runs they show training; then every tab closes."""
        records = [s.record() for s in self.seats]
        training = sum(st == "running" for s in self.seats for st, _, _ in s.counters())
        for s in self.seats:
            s.close()
        return records, training


@dataclass
class Seat:
    run_ids: list[str]
    browser_id: str
    """The identity its client's cookie carried: reopened with it, the page is that browser's."""
    shown: dict[str, int] = field(default_factory=dict)


async def _all(coros) -> list:
    return await asyncio.gather(*coros)


class ProtoClients:
    """N browserless sessions speaking Streamlit's websocket protocol and polling the live feed
    as the page's frame does (bench/_wsclient.py), on an asyncio loop in a side thread: what the
    server delivers, with no rendering cost."""

    label = "websocket protocol clients (no rendering)"

    def __init__(self, url: str) -> None:
        self.url, self.seats, self.clients = url, [], []
        self.loop = asyncio.new_event_loop()
        threading.Thread(target=self.loop.run_forever, name="bench-ws", daemon=True).start()

    def _call(self, coro, timeout: float = 120):
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def start(self, n: int, seeds: int, episodes: int) -> list[str]:
        self.clients = [ProtoSession(self.url) for _ in range(n)]
        for c in self.clients:
            self._call(c.open())
            c.set_text("seeds", str(seeds))
            c.set_text("episodes", str(episodes))
            c.set_options("speed", ["20"])
        self._call(_all(c.press("start") for c in self.clients))
        started = self._call(_all(c.wait_runs(2) for c in self.clients), 180)
        self.seats = [Seat(ids, c.browser_id) for c, ids in zip(self.clients, started)]
        return [
            f"session {i}: Start made {len(s.run_ids)} runs, not 2"
            for i, s in enumerate(self.seats)
            if len(s.run_ids) != 2
        ]

    def finish(self) -> tuple[list[dict], int]:
        records = [
            {
                "counters": [[t, ""] for t in c.changes],
                "chart": [[t, ""] for t in c.chart],
                "errors": [[0, e] for e in c.errors],
            }
            for c in self.clients
        ]
        print(
            f"  live feed: {sum(c.polls for c in self.clients)} answers over the run, "
            f"{sum(c.reruns_asked for c in self.clients)} status-change reruns asked",
            flush=True,
        )
        training = sum(st == "running" for c in self.clients for st, _, _ in c.counters())
        self._call(_all(c.close() for c in self.clients))
        self.loop.call_soon_threadsafe(self.loop.stop)
        return records, training


def verify(browser, url: str, s: Session) -> list[str]:
    """Open the session's URL again (what a reload or a bookmark does: a new session with the
    ?run= ids), check it finds both runs, press Stop on them, note the episodes shown."""
    try:
        again = Session.open(browser, url, s.run_ids, s.browser_id)
    except PlaywrightError as exc:
        return [f"reopening the page failed: {str(exc).splitlines()[0]}"]
    try:
        deadline = time.monotonic() + 30
        while len(again.counters()) < len(s.run_ids) and time.monotonic() < deadline:
            again.page.wait_for_timeout(250)
        problems = []
        if len(again.counters()) != len(s.run_ids):
            problems.append(f"reopened with ?run=, the page shows {len(again.counters())} of its {len(s.run_ids)} runs")
        if not again.stop_runs():
            problems.append(f"runs still training 60 s after pressing Stop: {again.counters()}")
        again.page.wait_for_timeout(1500)  # the fragment's last tick after the stop
        s.shown = {rid: c[1] for rid, c in zip(again.url_run_ids(), again.counters())}
        return problems + [text for _, text in (again.record() or {"errors": []})["errors"]]
    except PlaywrightError as exc:
        return [f"reopened page stopped answering: {str(exc).splitlines()[0]}"]
    finally:
        again.close()


def row(name: str, values: list[float], unit: str = "s", scale: float = 1.0) -> None:
    print(
        f"  {name:<34} {len(values):>6}  {pct(values, 50) * scale:>8.3f}  {pct(values, 95) * scale:>8.3f}  "
        f"{max(values, default=float('nan')) * scale:>8.3f}  {unit}",
        flush=True,
    )


def report_window(
    records: list[dict],
    t_from: float,
    t_to: float,
    health: list[float],
    procs: ProcSampler,
    cold_threads: int,
    cpu: tuple[float, float, float],
) -> float:
    """Print what the clients saw in the window (``health``: the window's health latencies);
    returns the p95 refresh latency."""
    counter_gaps = [g for r in records for g in change_gaps(r["counters"], t_from, t_to)]
    chart_gaps = [g for r in records for g in change_gaps(r["chart"], t_from, t_to)]
    rss = [s[1] for s in procs.samples]
    thr = [s[2] for s in procs.samples]
    print(f"  {'measure':<34} {'count':>6}  {'p50':>8}  {'p95':>8}  {'max':>8}")
    row("refresh: episode counter changes", counter_gaps)
    if any(r["chart"] for r in records):
        row("refresh: return chart changes", chart_gaps)
    row("/_stcore/health latency", health, "ms", 1e3)
    print(f"  {'server RSS (MB): start/end/max':<34} {rss[0]:.0f} / {rss[-1]:.0f} / {max(rss):.0f}")
    print(f"  {'server threads: cold/end/max':<34} {cold_threads} / {thr[-1]} / {max(thr)}")
    server, clients, machine = cpu
    print(
        f"  {'CPU in the window (100% = 1 core)':<34} server {server * 100:.0f}%, clients {clients * 100:.0f}%, "
        f"whole machine {machine * os.cpu_count() * 100:.0f}% of {os.cpu_count() * 100}%",
        flush=True,
    )
    return pct(counter_gaps, 95) if counter_gaps else float("inf")


def main() -> int:
    args = parse()
    n = args.sessions
    tmp = Path(tempfile.mkdtemp(prefix="rlinf-load-"))
    db = tmp / "runs.sqlite"
    # every simulated user comes from 127.0.0.1: the per-address share must not stand for one user here
    env = {
        "RLINF_MAX_RUNS": str(2 * n + 2),
        "RLINF_MAX_RUNS_PER_SESSION": "2",
        "RLINF_MAX_RUNS_PER_ADDRESS": str(2 * n + 2),
        "RLINF_IDLE_TIMEOUT": "600",
    }
    print(
        f"load test {datetime.now():%Y-%m-%d %H:%M}: {n} sessions x 2 runs x {args.seeds} seeds, "
        f"throttled 20 episodes/s, {args.duration:g} s window, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.2f} at start",
        flush=True,
    )
    server = Server(db, env=env, app=args.app).start()
    watchdog(args.duration + 180 + 30 * n, server)
    pid = server.proc.pid
    procs = ProcSampler(pid, every=1.0)
    health = HealthPoller(server.url, every=0.5)
    cold_threads = procs.sample()[2]
    procs.start()
    health.start()
    errors: list[str] = []
    sessions: list = []
    health_window: list[float] = []
    refreshes: list[int] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            t_setup = time.monotonic()
            clients = BrowserClients(browser, server.url) if args.clients == "browser" else ProtoClients(server.url)
            errors += clients.start(n, args.seeds, args.episodes)
            print(
                f"  {n} sessions ({clients.label}) started their runs in {time.monotonic() - t_setup:.1f} s", flush=True
            )
            time.sleep(args.settle)
            t_from, w0, cpu0, busy0 = time.time() * 1000, time.monotonic(), cpu_seconds(pid), machine_busy()
            h0 = len(health.latencies)
            clients0 = tree_cpu_seconds(os.getpid(), exclude=pid)
            while (left := w0 + args.duration - time.monotonic()) > 0:
                time.sleep(min(10.0, left))
                _, rss, thr = procs.samples[-1]
                print(
                    f"  t={time.monotonic() - w0:5.1f}s  RSS {rss:6.1f} MB  threads {thr}  "
                    f"health p95 {pct(health.latencies, 95) * 1e3:.0f} ms",
                    flush=True,
                )
            t_to, window = time.time() * 1000, time.monotonic() - w0
            health_window = health.latencies[h0:]  # the same sample for the table and the verdict
            cpu_server = (cpu_seconds(pid) - cpu0) / window
            cpu_clients = (tree_cpu_seconds(os.getpid(), exclude=pid) - clients0) / window
            busy1 = machine_busy()
            machine = (busy1[0] - busy0[0]) / max(1, busy1[1] - busy0[1])
            records, training = clients.finish()  # the window is over: every tab closes, the runs keep training
            sessions = clients.seats
            print(
                f"\n== load test: {n} sessions, {2 * n} runs ({training} training at the end of the "
                f"{window:.0f} s window); {clients.label} and the server on {os.cpu_count()} cores =="
            )
            p95 = report_window(
                records, t_from, t_to, health_window, procs, cold_threads, (cpu_server, cpu_clients, machine)
            )
            refreshes = [len(change_gaps(r["counters"], t_from, t_to)) for r in records]
            # then, one tab at a time, reopen each session's URL, stop its runs, and check the store
            for i, s in enumerate(sessions):
                errors += [f"session {i}: {text}" for _, text in records[i]["errors"]]
                errors += [f"session {i}: {p}" for p in verify(browser, server.url, s)]
            browser.close()
    finally:
        health.halt()
        procs.halt()
        server.stop()
    run_ids = [r for s in sessions for r in s.run_ids]
    shown = {rid: count for s in sessions for rid, count in s.shown.items()}
    statuses, store_problems = check_store(db, run_ids, shown)
    lost = [p for p in store_problems if p.startswith("lost")]
    log_errors = server_log_errors(server.log)
    n_errors = len(errors) + len(health.failures) + len(store_problems) - len(lost) + len(log_errors)
    print(f"  {'health-check failures':<34} {len(health.failures)}")
    print(f"  {'page errors':<34} {len(errors)}")
    print(f"  {'server log errors':<34} {len(log_errors)}")
    print(f"  {'runs: final status in the store':<34} {statuses}")
    print(f"  {'store problems / lost runs':<34} {len(store_problems) - len(lost)} / {len(lost)}")
    for line in (errors + health.failures[:5] + store_problems + log_errors)[:20]:
        print(f"    ! {line}")
    print(f"  {'load average at the end (1 min)':<34} {os.getloadavg()[0]:.2f}")
    target, health_target = (P95_TARGET_S, HEALTH_TARGET_S) if n <= 10 else (2 * P95_TARGET_S, 2 * HEALTH_TARGET_S)
    health95 = pct(health_window, 95)
    ok = p95 <= target and health95 <= health_target and n_errors == 0 and not lost
    if ok:
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        print(f"  server log and run store kept in {tmp}")
    print(
        f"{'PASS' if ok else 'FAIL'}: N={n} ({args.clients} clients), "
        f"p95 refresh {p95:.2f} s (target <= {target:g} s), "
        f"health p95 {health95:.2f} s (target <= {health_target:g} s), "
        f"{n_errors} errors, {len(lost)} lost runs (targets 0)"
    )
    if args.json:
        verdict = dict(sessions=n, p95_refresh_s=p95, health_p95_s=health95, errors=n_errors, lost=len(lost))
        args.json.write_text(json.dumps({**verdict, "refreshes_per_session": refreshes, "pass": ok}))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
