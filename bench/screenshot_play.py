"""The README's picture of the Play page, from a real server in Debian's chromium at 1400 px.

    .venv/bin/python -m bench.screenshot_play [--out docs]

Plays twelve episodes on the deterministic cliff with the arrow keys (six patterns twice: the
shortest path, wider detours, a wobble, a fall off the cliff, a kink), fits β and ε, recovers
the reward by IRL, and saves the whole page as screenshot-play.png.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS
from harness.server import ROOT, Server

U, R, D, L = "ArrowUp", "ArrowRight", "ArrowDown", "ArrowLeft"
EPISODES = [
    [U] + [R] * 11 + [D],
    [U, U] + [R] * 11 + [D, D],
    [U, U, U] + [R] * 11 + [D, D, D],
    [U, R, R, L] + [R] * 10 + [D],
    [R, U] + [R] * 11 + [D],
    [U] + [R] * 5 + [U] + [R] * 6 + [D, D],
] * 2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    out = parser.parse_args().out
    server = Server(Path(tempfile.mkdtemp()) / "runs.sqlite").start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 3400})
            page.goto(f"{server.url}/play")
            board = page.frame_locator("iframe[title='ui.play_grid.play_grid']").locator("#board")
            board.locator(".cell").first.wait_for()
            board.click()
            for n, keys in enumerate(EPISODES):
                for key in keys:
                    board.press(key)
                page.get_by_text(f"Kept episode {n} in set").wait_for(timeout=30_000)
            time.sleep(3)  # the last episode's rerun is done
            page.get_by_role("button", name="Fit β and ε").click()
            page.get_by_text("nats per step; ε-greedy").first.wait_for(timeout=600_000)
            page.get_by_role("button", name="Recover the reward").click()
            page.get_by_text("Recovered reward (nats").first.wait_for(timeout=600_000)
            time.sleep(2)
            page.screenshot(path=out / "screenshot-play.png")
            print(f"wrote {out / 'screenshot-play.png'}")
            browser.close()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
