"""Soak: minutes of continuous training and polling, then every session closes and the worker
threads must go away by themselves.

    .venv/bin/python -m bench.soak --minutes 10

Starts its own `streamlit run app.py` on a free 127.0.0.1 port (run store in a temp dir,
RLINF_IDLE_TIMEOUT short, 20 s by default, so the end is bounded). One headless Debian chromium;
each session a browser context on the Train page, starting Q-learning + soft Q (3 seeds,
throttled at 20 episodes/s, 1200 episodes: about a minute of training), and again when they finish.
Each time a session's runs finish it presses Remove on them and Start again; every
``--churn``-th cycle it instead closes the tab while its runs still train (they must stop
themselves after the idle timeout) and a new session takes its place.

Measured: server RSS (VmRSS of the server process and its children, /proc) every
``--sample-every`` seconds; growth = highest RSS after the warm-up (the first ``--warmup``
minutes) minus the RSS at the end of the warm-up (target < 100 MB), with the end-of-run value and
a least-squares slope for context. Threads: Python 3.11 does not name OS threads, so the
``rlinf-run-*`` workers cannot be told apart from outside; the server's total thread count is
taken cold (before any session), and warm (after one session loaded the page, trained a short
3-seed run, removed it and closed: the manager, the kernel's thread pool and Streamlit's own
threads exist from then on); after the soak every session closes and the count must come back
to the warm baseline within the idle timeout plus a grace period. Also counted: page errors,
failed health checks, runs lost from the store or left with status running/error.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
import threading
import time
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
    check_store,
    pct,
    server_log_errors,
    thread_names,
    threads,
)
from harness.server import Server

GROWTH_TARGET_MB = 100.0
GRACE_S = 15.0


def parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10, help="soak length (1-240)")
    ap.add_argument("--sessions", type=int, default=3, help="concurrent sessions (1-20)")
    ap.add_argument("--warmup", type=float, default=2, help="minutes before RSS growth is counted")
    ap.add_argument("--sample-every", type=float, default=5, help="seconds between RSS samples")
    ap.add_argument("--idle-timeout", type=float, default=20, help="RLINF_IDLE_TIMEOUT of the server, s")
    ap.add_argument("--episodes", type=int, default=1200, help="episodes per run (throttled at 20/s: about a minute)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--churn", type=int, default=4, help="every n-th cycle a session closes mid-training")
    args = ap.parse_args()
    if not 1 <= args.minutes <= 240 or not 1 <= args.sessions <= 20 or args.warmup >= args.minutes:
        ap.error("--minutes must be 1-240, --sessions 1-20, --warmup < --minutes")
    return args


def watchdog(seconds: float, server: Server) -> None:
    def fire() -> None:
        print(f"FAIL: soak did not finish within {seconds:.0f} s; stopping the server", flush=True)
        server.stop()
        os._exit(2)

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()


class Slot:
    """One seat of the classroom: a session that keeps training, and sometimes leaves."""

    def __init__(self, index: int, browser, url: str, args: argparse.Namespace) -> None:
        self.index, self.browser, self.url, self.args = index, browser, url, args
        self.cycles = 0
        self.run_ids: list[str] = []
        self.abandoned: list[str] = []
        self.errors: list[str] = []
        self.session = self._open()

    def _open(self) -> Session:
        s = Session.open(self.browser, self.url)
        s.prepare(seeds=self.args.seeds, episodes=self.args.episodes)
        return s

    def start(self) -> None:
        s = self.session
        s.press_start()
        new = s.wait_started()
        if len(new) != 2:
            self.errors.append(f"Start made {len(new)} runs, not 2")
        self.run_ids += new
        self.started = time.monotonic()

    def step(self) -> None:
        """Restart finished runs; on a churn cycle leave mid-training and let a new tab sit down."""
        s = self.session
        counters = s.counters()
        churn = (self.cycles + 1) % self.args.churn == 0
        if churn and time.monotonic() - self.started > 5:
            self.abandoned += s.url_run_ids()
            self.close()
            self.session = self._open()
        elif counters and all(st in ("done", "stopped") for st, _, _ in counters):
            if not s.remove_runs():
                self.errors.append(f"runs still listed after Remove: {s.counters()}")
        else:
            return
        self.cycles += 1
        self.start()

    def close(self) -> None:
        rec = self.session.record() or {"errors": []}
        self.errors += [text for _, text in rec["errors"]]
        self.session.close()


def census(names: list[str] | None) -> str:
    """' (py-spy: 2 rlinf-run-*, 6 AnyIO worker thread, ...)', or '' without py-spy."""
    if names is None:
        return ""
    counts: dict[str, int] = {}
    for name in names:
        key = "rlinf-run-*" if name.startswith("rlinf-run-") else re.sub(r"[-_]?\d+(_\d+)?$", "-*", name)
        counts[key] = counts.get(key, 0) + 1
    return " (py-spy: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + ")"


def _status(db: Path, run_id: str) -> str | None:
    from rlinf.store.runstore import RunStore

    with RunStore(db) as store:
        try:
            return store.get_run(run_id).status
        except KeyError:
            return None


def main() -> int:
    args = parse()
    tmp = Path(tempfile.mkdtemp(prefix="rlinf-soak-"))
    db = tmp / "runs.sqlite"
    # closed tabs leave runs training until the idle timeout: room for them beside the open tabs' runs
    cap = str(4 * args.sessions + 2)  # every simulated user comes from 127.0.0.1: no per-address share
    env = {"RLINF_MAX_RUNS": cap, "RLINF_MAX_RUNS_PER_ADDRESS": cap, "RLINF_IDLE_TIMEOUT": f"{args.idle_timeout:g}"}
    print(
        f"soak {datetime.now():%Y-%m-%d %H:%M}: {args.minutes:g} min, {args.sessions} sessions x 2 runs x "
        f"{args.seeds} seeds x {args.episodes} episodes (throttled 20/s), idle timeout {args.idle_timeout:g} s, "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start",
        flush=True,
    )
    server = Server(db, env=env).start()
    watchdog(args.minutes * 60 + args.idle_timeout + 420, server)
    pid = server.proc.pid
    time.sleep(2)
    cold = threads(pid)
    procs = ProcSampler(pid, every=args.sample_every)
    health = HealthPoller(server.url, every=2.0)
    slots: list[Slot] = []
    errors: list[str] = []
    run_ids: list[str] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            prime = Session.open(browser, server.url)
            prime.prepare(seeds=args.seeds, episodes=50, throttled=False)
            prime.press_start()
            run_ids += prime.wait_started()
            deadline = time.monotonic() + 60
            while any(st != "done" for st, _, _ in prime.counters()) and time.monotonic() < deadline:
                time.sleep(0.5)
            prime.remove_runs()
            prime.close()
            time.sleep(5)
            warm = threads(pid)
            warm_names = thread_names(pid)
            print(f"  threads: cold {cold}, warm {warm}{census(warm_names)}", flush=True)

            procs.start()
            health.start()
            t0 = time.monotonic()
            slots = [Slot(i, browser, server.url, args) for i in range(args.sessions)]
            for slot in slots:
                slot.start()
            next_print = t0 + 60
            while time.monotonic() < t0 + args.minutes * 60:
                for slot in slots:
                    try:
                        slot.step()
                    except PlaywrightError as exc:
                        slot.errors.append(f"page stopped answering: {str(exc).splitlines()[0]}")
                        slot.session = slot._open()
                        slot.start()
                if time.monotonic() >= next_print:
                    _, rss, thr = procs.samples[-1]
                    print(
                        f"  t={(time.monotonic() - t0) / 60:4.1f} min  RSS {rss:6.1f} MB  threads {thr:3d}  "
                        f"runs started {sum(len(s.run_ids) for s in slots)}",
                        flush=True,
                    )
                    next_print += 60
                time.sleep(2)
            t_soak_end = time.monotonic()
            for slot in slots:
                slot.abandoned += slot.session.url_run_ids()
                try:
                    slot.close()
                except PlaywrightError as exc:
                    slot.errors.append(f"closing: {exc}")
            browser.close()
        # every session is gone: the runs still training must stop after the idle timeout
        t_closed = time.monotonic()
        back_after = None
        while time.monotonic() < t_closed + args.idle_timeout + 60:
            if threads(pid) <= warm and back_after is None:
                back_after = time.monotonic() - t_closed
            if back_after is not None and time.monotonic() > t_closed + back_after + GRACE_S:
                break
            time.sleep(1)
        final = threads(pid)
        final_names = thread_names(pid)
    finally:
        health.halt()
        procs.halt()
        server.stop()

    for slot in slots:
        run_ids += slot.run_ids
        errors += [f"session {slot.index}: {e}" for e in slot.errors]
    statuses, store_problems = check_store(db, run_ids)
    lost = [p for p in store_problems if p.startswith("lost")]
    log_errors = server_log_errors(server.log)

    samples = [(t - t0, rss, thr) for t, rss, thr in procs.samples if t <= t_soak_end]
    warm_end = args.warmup * 60
    at_warm = min(samples, key=lambda s: abs(s[0] - warm_end))[1]
    after = [s for s in samples if s[0] >= warm_end]
    peak = max(s[1] for s in after)
    end_rss = samples[-1][1]
    growth = peak - at_warm
    xs, ys = [s[0] / 60 for s in after], [s[1] for s in after]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / max(1e-9, sum((x - mx) ** 2 for x in xs))
    n_errors = len(errors) + len(health.failures) + len(store_problems) - len(lost) + len(log_errors)

    left = [r for s in slots for r in s.abandoned]
    idle_stopped = sum(_status(db, r) == "stopped" for r in left)
    print()
    print(
        f"== soak: {args.minutes:g} min, {args.sessions} sessions, {len(run_ids)} runs started; closed tabs "
        f"left {len(left)} runs training: {idle_stopped} stopped by the idle timeout, "
        f"{len(left) - idle_stopped} finished first =="
    )
    step = max(1, round(30 / args.sample_every))
    print("  RSS over time (MB): " + "  ".join(f"{t / 60:.1f}m {rss:.0f}" for t, rss, _ in samples[::step]))
    print(f"  {'RSS at warm-up end (' + f'{args.warmup:g} min)':<36} {at_warm:.1f} MB")
    print(f"  {'RSS peak after warm-up / at the end':<36} {peak:.1f} / {end_rss:.1f} MB")
    print(f"  {'RSS growth after warm-up (peak)':<36} {growth:+.1f} MB (slope {slope:+.2f} MB/min)")
    print(f"  {'threads: cold / warm / peak':<36} {cold} / {warm} / {max(s[2] for s in samples)}")
    back = "never" if back_after is None else f"{back_after:.0f} s after the last tab closed"
    print(f"  {'threads after idle stop + grace':<36} {final} (back to <= warm: {back})")
    if final_names is not None:
        print(f"  {'py-spy census warm -> final':<36}{census(warm_names)}  ->{census(final_names)}")
    workers_left = None if final_names is None else sum(n.startswith("rlinf-run-") for n in final_names)
    print(
        f"  {'/_stcore/health latency p50/p95/max':<36} {pct(health.latencies, 50) * 1e3:.0f} / "
        f"{pct(health.latencies, 95) * 1e3:.0f} / {max(health.latencies, default=0) * 1e3:.0f} ms, "
        f"{len(health.failures)} failures"
    )
    print(f"  {'page errors / server log errors':<36} {len(errors)} / {len(log_errors)}")
    print(f"  {'runs: final status in the store':<36} {statuses}")
    print(f"  {'store problems / lost runs':<36} {len(store_problems) - len(lost)} / {len(lost)}")
    for line in (errors + health.failures[:5] + store_problems + log_errors)[:20]:
        print(f"    ! {line}")
    print(f"  {'load average at the end (1 min)':<36} {os.getloadavg()[0]:.2f}")
    # the worker threads are back to none: the total is back to the warm baseline, or (if a
    # Streamlit/anyio pool grew under load and keeps its threads) py-spy sees no rlinf-run-* thread
    threads_ok = final <= warm or workers_left == 0
    ok = growth < GROWTH_TARGET_MB and threads_ok and n_errors == 0 and not lost
    if ok:
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        print(f"  server log and run store kept in {tmp}")
    print(
        f"{'PASS' if ok else 'FAIL'}: RSS growth {growth:+.1f} MB after warm-up (target < {GROWTH_TARGET_MB:g} MB), "
        f"threads {final} after idle stop vs warm baseline {warm} (cold {cold})"
        f"{'' if workers_left is None else f', {workers_left} rlinf-run-* threads left'}, {n_errors} errors, "
        f"{len(lost)} lost runs"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
