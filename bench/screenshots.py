"""The README's pictures, taken from a real server in Debian's chromium at 1400 px and 390 px.

    .venv/bin/python -m bench.screenshots [--out docs]

Trains the study's Fig. 3.4 preset (Q-learning and soft Q at β = 1, 5 seeds, 1000 episodes)
at full speed, then saves the Train page mid-way and each grid-picture mode once the runs are
done: screenshot-train.png, picture-v.png, picture-q.png, picture-visits.png, and the page on a
390 px phone, screenshot-phone.png. Then every page of the menu, its main button pressed (the
solvers jumped to convergence, the multi-goal agents trained, ...), whole, at both widths:
page-<name>-1400.png and page-<name>-390.png.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path
from urllib.parse import urlsplit

from playwright.sync_api import Page, sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS, live
from harness.server import ROOT, Server
from ui.menu import MENU

MODES = {"v": "V(s) and π(a|s) arrows", "q": "Q(s, a) triangles", "visits": "state visits"}
WIDTHS = (1400, 390)
BUTTONS = {  # the button that fills a page, and text that says it is done
    "beta_sweep": ("Run the sweep", re.compile(r"Download")),
    "dp_steps": ("Jump to convergence", re.compile(r"converged at sweep")),
    "multigoal": ("Train hard and soft agents", re.compile(r"Download rollouts CSV")),
    "finetune": ("2 · Fine-tune on the variant", re.compile(r"Download fine-tuning CSV")),
    "robustness": ("Run the study", re.compile(r"Download the robustness CSV")),
}


def every_page(browser, url: str, query: str, out: Path, only: set[str] | None = None) -> None:
    """Each page of the menu whole at each width, after its main button (the Train page with its
    runs); ``only``: these page names."""
    for script in [p for entries in MENU.values() for p, *_ in entries]:
        path = "" if script == "app.py" else Path(script).stem
        name = (path or "train").replace("_", "-")
        if only and name not in only:
            continue
        button, done = BUTTONS.get(path, (None, None))
        for width in WIDTHS:
            page = browser.new_page(viewport={"width": width, "height": 900})
            page.goto(f"{url}/{path}?{query}" if query else f"{url}/{path}")
            page.get_by_role("heading").first.wait_for(timeout=60_000)
            if button:
                page.get_by_role("button", name=button).click()
                # a button with help text is drawn twice, once hidden: wait for the one on screen
                page.get_by_text(done).filter(visible=True).first.wait_for(timeout=180_000)
            # Streamlit scrolls inside its main area: a window as tall as the page shows it whole
            # (a taller window lets frames grow, so until the height holds)
            height = 900
            for _ in range(4):
                time.sleep(3)  # charts and frames settle
                if not path:  # the Train page's live frames draw their curves and pictures
                    live(page).locator(".uplot").first.wait_for(timeout=60_000)
                    page.frame_locator(".st-key-pictures iframe").locator(".main-svg").first.wait_for(timeout=60_000)
                tall = int(page.evaluate("() => document.querySelector('[data-testid=stMain]').scrollHeight"))
                if tall <= height:
                    break
                height = min(tall + 40, 14_000)
                page.set_viewport_size({"width": width, "height": height})
            page.screenshot(path=out / f"page-{name}-{width}.png")
            print(f"wrote {out / f'page-{name}-{width}.png'}")
            page.close()


def pictures_box(page: Page):
    """The bordered container that holds the picture options and the grids."""
    return page.locator(".st-key-pictures")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    parser.add_argument("--only", help="comma-separated page names (train, theory, dp-steps, ...)")
    args = parser.parse_args()
    out, only = args.out, set(args.only.split(",")) if args.only else None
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
            every_page(browser, server.url, urlsplit(page.url).query, out, only)
            browser.close()
        print(f"wrote {out / 'screenshot-train.png'} and {out / 'screenshot-phone.png'}")
    finally:
        server.stop()


if __name__ == "__main__":
    main()
