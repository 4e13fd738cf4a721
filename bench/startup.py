"""How soon the dashboard is usable: server start -> /_stcore/health, health -> the Train page
interactive (its Start button visible and enabled), and Start -> a moving reward curve (drawn,
then redrawn with more episodes) with the page's default settings, in Debian's chromium.

    .venv/bin/python -m bench.startup

Runs with an empty numba cache (NUMBA_CACHE_DIR in a temp dir), as on a fresh checkout, and
again with the cache warm. Targets: interactive within 3 s of the server being up; a moving
curve within 3 s of the first Start.
"""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS, curves_js
from harness.server import Server

POINTS_JS = curves_js("return curves.length ? curves[0].data[0].length : 0;")  # the return chart's points


def measure(browser, cache_dir: str) -> tuple[float, float, float, float]:
    """Seconds to healthy, from healthy to interactive, from Start to the first curve, and from
    Start to that curve having moved (redrawn with more points)."""
    tmp = Path(tempfile.mkdtemp())
    server = Server(tmp / "runs.sqlite", env={"NUMBA_CACHE_DIR": cache_dir})
    t0 = time.perf_counter()
    server.start()
    healthy = time.perf_counter()
    try:
        page = browser.new_page()
        page.goto(server.url)
        start = page.get_by_role("button", name=re.compile("Start"))
        start.wait_for(state="visible", timeout=60_000)
        while not start.is_enabled():
            time.sleep(0.02)
        interactive = time.perf_counter()
        start.click()
        page.wait_for_function(f"() => ({POINTS_JS})() > 0", timeout=120_000, polling=50)
        drawn = time.perf_counter()
        first = page.evaluate(POINTS_JS)
        page.wait_for_function(f"() => ({POINTS_JS})() > {first}", timeout=120_000, polling=50)
        moving = time.perf_counter()
        page.close()
    finally:
        server.stop()
    return healthy - t0, interactive - healthy, drawn - interactive, moving - interactive


def main() -> None:
    cache = tempfile.mkdtemp(prefix="numba-cache-")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for label in ("cold numba cache", "warm numba cache"):
            up, ready, drawn, moving = measure(browser, cache)
            print(
                f"{label}: server healthy after {up:.2f} s; page interactive {ready:.2f} s later "
                f"(target < 3 s); after Start the curve is drawn in {drawn:.2f} s and moving in "
                f"{moving:.2f} s (target < 3 s)"
            )
        browser.close()


if __name__ == "__main__":
    main()
