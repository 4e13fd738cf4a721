"""The README's pictures, taken from a real server in Debian's chromium at 1400 px.

    .venv/bin/python -m bench.screenshots [--out docs]

Trains the study's Fig. 3.4 preset (Q-learning and soft Q at β = 1, 5 seeds, 1000 episodes)
at full speed, then saves the Train page mid-way and each grid-picture mode once the runs are
done: screenshot-train.png, picture-v.png, picture-q.png, picture-visits.png, and the page on a
390 px phone, screenshot-phone.png.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from playwright.sync_api import Page, sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS, live
from harness.server import ROOT, Server

MODES = {"v": "V(s) and π(a|s) arrows", "q": "Q(s, a) triangles", "visits": "state visits"}


def pictures_box(page: Page):
    """The bordered container that holds the picture options and the grids."""
    return page.locator(".st-key-pictures")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    server = Server(Path(tempfile.mkdtemp()) / "runs.sqlite").start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(server.url)
            page.get_by_role("button", name=re.compile("Run Fig. 3.4")).click()
            page.mouse.move(5, 995)  # off the button: its tooltip would cover the form
            live(page).get_by_text(re.compile(r"running · episode [1-9]\d\d/1000")).first.wait_for(timeout=60_000)
            time.sleep(1.5)
            page.screenshot(path=out / "screenshot-train.png")
            live(page).get_by_text("done · episode 1000/1000").first.wait_for(timeout=120_000)
            time.sleep(2)
            for mode, label in MODES.items():
                page.get_by_text(label, exact=True).click()
                time.sleep(3)
                box = pictures_box(page)
                box.scroll_into_view_if_needed()
                box.screenshot(path=out / f"picture-{mode}.png")
                print(f"wrote {out / f'picture-{mode}.png'}")
            phone = browser.new_page(viewport={"width": 390, "height": 844})
            phone.goto(page.url)
            live(phone).get_by_text(re.compile("done · episode 1000/1000")).first.wait_for(timeout=60_000)
            live(phone).get_by_text(re.compile("done · episode 1000/1000")).first.scroll_into_view_if_needed()
            time.sleep(1.5)
            phone.screenshot(path=out / "screenshot-phone.png")
            browser.close()
        print(f"wrote {out / 'screenshot-train.png'} and {out / 'screenshot-phone.png'}")
    finally:
        server.stop()


if __name__ == "__main__":
    main()
