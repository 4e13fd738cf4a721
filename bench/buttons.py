"""Clicks under heavy training: how long the Train page takes to answer Pause, Resume, Stop,
Remove, Remove all and a page change while 4 runs x 100 seeds train at full speed.

    .venv/bin/python -m bench.buttons

Starts its own `streamlit run app.py` on a free 127.0.0.1 port (run store in a temp dir) and one
Debian chromium page (the real frontend). The form starts Q-learning and soft Q at β = 1, 10 and
100 (4 runs), 100 seeds, 100,000 episodes, speed max. Once they train, each click is timed from
the click to the page showing its effect: Pause (the run's Resume button appears), Resume (its
Pause button is back), Stop (its Stop button is disabled), Remove (its line is gone), the menu's
Run library and Train links (the other page's title, then the form), and Remove all (no run
line left). ``--repeats`` pause/resume pairs are timed. Target: every click answered within 1 s.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

from playwright.sync_api import sync_playwright

from bench._harness import CHROMIUM, CHROMIUM_ARGS, Session, pct
from harness.server import Server

TARGET_S = 1.0
EXISTS = "k => !!document.querySelector(`.st-key-${k} button`)"
GONE = "k => !document.querySelector(`.st-key-${k} button`)"
DISABLED = "k => { const b = document.querySelector(`.st-key-${k} button`); return !!b && b.disabled; }"


def parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds per run (1-1000)")
    ap.add_argument("--episodes", type=int, default=100_000, help="episodes per run")
    ap.add_argument("--warmup", type=float, default=8, help="seconds of training before the first click")
    ap.add_argument("--repeats", type=int, default=3, help="pause/resume pairs to time (1-20)")
    args = ap.parse_args()
    if not 1 <= args.seeds <= 1000 or not 1 <= args.repeats <= 20:
        ap.error("--seeds must be 1-1000 and --repeats 1-20")
    return args


def click(page, key: str, until: str, arg: str, timeout_s: float = 60) -> float:
    """Click the button keyed ``key`` and return the seconds until ``until(arg)`` holds in the page."""
    page.wait_for_function(EXISTS, arg=key, timeout=timeout_s * 1000)
    t0 = time.perf_counter()
    page.evaluate("k => document.querySelector(`.st-key-${k} button`).click()", key)
    page.wait_for_function(until, arg=arg, timeout=timeout_s * 1000, polling=20)
    took = time.perf_counter() - t0
    print(f"  {key[:40]:<40} {took:6.3f} s", flush=True)
    return took


def link(page, name: str, then: str) -> float:
    """Click the menu link ``name`` and return the seconds until the text ``then`` shows."""
    t0 = time.perf_counter()
    page.get_by_role("link", name=name).click(no_wait_after=True)
    page.get_by_text(then, exact=True).first.wait_for(timeout=60_000)
    took = time.perf_counter() - t0
    print(f"  {name:<40} {took:6.3f} s", flush=True)
    return took


def main() -> int:
    args = parse()
    tmp = Path(tempfile.mkdtemp(prefix="rlinf-buttons-"))
    env = {"RLINF_MAX_RUNS": "8", "RLINF_MAX_RUNS_PER_SESSION": "4"}
    print(
        f"buttons {datetime.now():%Y-%m-%d %H:%M}: 4 runs x {args.seeds} seeds x {args.episodes} episodes at "
        f"speed max, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start",
        flush=True,
    )
    server = Server(tmp / "runs.sqlite", env=env).start()
    times: dict[str, list[float]] = {}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            s = Session.open(browser, server.url)
            pg = s.page
            pg.get_by_label("β for soft Q", exact=True).fill("1, 10, 100")
            pg.get_by_label("β for soft Q", exact=True).press("Enter")
            s.prepare(seeds=args.seeds, episodes=args.episodes, throttled=False)
            s.press_start()
            ids = s.wait_started(4, timeout=120)
            if len(ids) != 4:
                print(f"FAIL: Start made {len(ids)} runs, not 4")
                return 1
            time.sleep(args.warmup)
            a, b, c = ids[:3]
            for _ in range(args.repeats):
                times.setdefault("Pause", []).append(click(pg, f"pause-{a}", EXISTS, f"resume-{a}"))
                time.sleep(0.5)
                times.setdefault("Resume", []).append(click(pg, f"resume-{a}", EXISTS, f"pause-{a}"))
                time.sleep(1.0)
            times["Stop"] = [click(pg, f"stop-{b}", DISABLED, f"stop-{b}")]
            time.sleep(0.5)
            times["Remove"] = [click(pg, f"remove-{c}", GONE, f"remove-{c}")]
            time.sleep(0.5)
            times["page change: Run library"] = [link(pg, "Run library", "Run library")]
            time.sleep(0.5)
            times["page change: back to Train"] = [link(pg, "Train and watch", "New runs")]
            pg.locator(f".st-key-pause-{ids[3]} button").first.wait_for(timeout=60_000)
            time.sleep(1.0)
            no_runs = "() => !document.querySelector('[class*=st-key-pause-], [class*=st-key-resume-]')"
            times["Remove all"] = [click(pg, "remove-all", no_runs, "")]
            browser.close()
    finally:
        server.stop()
    print(f"  {'click':<28} {'count':>5}  {'p50':>7}  {'max':>7}  s")
    for name, values in times.items():
        print(f"  {name:<28} {len(values):>5}  {pct(values, 50):>7.3f}  {max(values):>7.3f}")
    worst = max(v for values in times.values() for v in values)
    print(f"  {'load average at the end (1 min)':<28} {os.getloadavg()[0]:.2f}")
    ok = worst <= TARGET_S
    print(f"{'PASS' if ok else 'FAIL'}: slowest click answered in {worst:.2f} s (target <= {TARGET_S:g} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
