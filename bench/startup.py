"""How soon the dashboard is usable: server start -> /_stcore/health, and health -> the Train
page interactive (its Start button visible and enabled) in Debian's chromium.

    .venv/bin/python bench/startup.py

Runs with an empty numba cache (NUMBA_CACHE_DIR in a temp dir), as on a fresh checkout, and
again with the cache warm. Target: interactive within 3 s of the server being up.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from playwright.sync_api import sync_playwright  # noqa: E402

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS, Server  # noqa: E402


def measure(browser, cache_dir: str) -> tuple[float, float, float]:
    """(seconds to healthy, seconds from healthy to interactive, seconds to first trained chunk)."""
    tmp = Path(tempfile.mkdtemp())
    server = Server(tmp / "runs.sqlite", env={"NUMBA_CACHE_DIR": cache_dir})
    t0 = time.perf_counter()
    server.start()
    healthy = time.perf_counter()
    try:
        page = browser.new_page()
        page.goto(server.url)
        start = page.get_by_role("button", name="Start")
        start.wait_for(state="visible", timeout=60_000)
        while not start.is_enabled():
            time.sleep(0.02)
        interactive = time.perf_counter()
        start.click()
        page.get_by_text("episode").first.wait_for(timeout=120_000)
        page.wait_for_function(
            "() => /episode [1-9]\\d*\\//.test(document.body.innerText)", timeout=120_000
        )
        trained = time.perf_counter()
        page.close()
    finally:
        server.stop()
    return healthy - t0, interactive - healthy, trained - interactive


def main() -> None:
    cache = tempfile.mkdtemp(prefix="numba-cache-")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for label in ("cold numba cache", "warm numba cache"):
            up, ready, first = measure(browser, cache)
            print(f"{label}: server healthy after {up:.2f} s; page interactive {ready:.2f} s later "
                  f"(target < 3 s); first episodes shown {first:.2f} s after Start")  # fmt: skip
        browser.close()


if __name__ == "__main__":
    main()
