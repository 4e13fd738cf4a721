"""Local first: started as a user starts it, the dashboard listens on loopback only, and no page
makes the browser contact any host but 127.0.0.1 (no usage statistics, no web fonts, no CDN).

Every request of every page is recorded; any that would leave 127.0.0.1 is aborted (so the test
itself never reaches outside) and fails the test."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import urlsplit

from playwright.sync_api import Browser, Route, expect

from harness.server import Server
from rlinf.core.config import TrainConfig
from rlinf.store import library
from rlinf.store.runstore import RunStore
from ui.menu import MENU

PAGES = [path for entries in MENU.values() for path, _, _ in entries]


def url_path(script: str) -> str:
    """The URL path Streamlit serves a script at: / for app.py, /name for pages/name.py."""
    return "" if script == "app.py" else Path(script).stem


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net shows them) of the sockets listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:  # 0A = LISTEN
                found.add(address)
    return found


def test_loopback_only_and_no_page_contacts_another_host(browser: Browser, tmp_path: Path) -> None:
    db = tmp_path / "runs.sqlite"
    with RunStore(db) as store:  # a stored run, so the library draws a chart
        library.train_and_save(TrainConfig(episodes=60, seeds=2), store, "stored")
    srv = Server(db, as_user=True).start()
    port, server = srv.port, srv.proc
    try:
        assert listening_addresses(port) == {"0100007F"}  # 127.0.0.1, not 0.0.0.0 or ::
        context = browser.new_context(viewport={"width": 1400, "height": 1800})
        requests: list[str] = []
        outside: list[str] = []

        def record(route: Route) -> None:
            url = route.request.url
            requests.append(url)
            if urlsplit(url).hostname == "127.0.0.1" or url.startswith(("data:", "blob:")):
                route.continue_()
            else:
                outside.append(url)
                route.abort()

        context.route("**/*", record)
        page = context.new_page()
        sockets: list[str] = []
        page.on("websocket", lambda ws: sockets.append(ws.url))
        for script in PAGES:
            page.goto(f"http://127.0.0.1:{port}/{url_path(script)}?run=stored")
            expect(page.locator(".st-key-menu")).to_be_visible(timeout=30_000)
            page.wait_for_load_state("networkidle")
            if script == "app.py":  # live figures: a component frame with its own uPlot and plotly.js, and the feed
                page.get_by_role("button", name="Start").click()
                curves = page.frame_locator(".st-key-curves iframe").locator(".uplot")
                expect(curves.first).to_be_visible(timeout=30_000)
                page.wait_for_load_state("networkidle")
            if script == "pages/library.py":
                page.get_by_role("combobox", name="Selected runs").fill("stored")
                page.get_by_role("option", name=re.compile(r"· stored$")).click()  # label · id
                expect(page.locator(".js-plotly-plot").first).to_be_visible(timeout=30_000)
                page.wait_for_load_state("networkidle")
        context.close()
    finally:
        server.terminate()
        server.wait(30)
    assert outside == [], outside
    assert len(requests) > 10 and sockets and all(urlsplit(u).hostname == "127.0.0.1" for u in sockets)
