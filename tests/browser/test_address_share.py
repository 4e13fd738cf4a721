"""Two browsers on one address (loopback: one user's browsers) get one share between them, in
chromium against a real server; and the store keeps a keyed hash of each cookie, never the
cookie. (The manager's rule itself: tests/test_address_share.py.)"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, expect

from harness.browser import live
from harness.server import Server
from ui.identity import COOKIE

ENV = {"RLINF_MAX_RUNS": "8", "RLINF_MAX_RUNS_PER_SESSION": "2", "RLINF_MAX_RUNS_PER_ADDRESS": "2"}


@pytest.fixture
def capped(tmp_path) -> Iterator[Server]:
    srv = Server(tmp_path / "runs.sqlite", env=ENV).start()
    yield srv
    srv.stop()


def _open(browser: Browser, srv: Server):
    context = browser.new_context(viewport={"width": 1400, "height": 1800})
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.goto(srv.url)
    page.get_by_role("textbox", name="Episodes", exact=True).fill("1000000")
    page.get_by_role("textbox", name="Episodes", exact=True).press("Tab")
    return context, page


def test_a_second_minted_identity_on_the_same_address_gets_no_second_share(capped: Server, browser: Browser) -> None:
    first, page = _open(browser, capped)
    second, other = _open(browser, capped)
    try:
        page.locator(".st-key-start button").click()  # Q-learning and soft Q: the address's 2
        expect(live(page).locator(".run-line")).to_have_count(2)
        other.locator(".st-key-start button").click()
        refusal = other.locator('[data-testid="stAlertContentError"]')
        expect(refusal).to_contain_text("one address (127.0.0.1) trains at most 2 at once", timeout=30_000)
        (cookie,) = [c["value"] for c in first.cookies() if c["name"] == COOKIE]
        (minted,) = [c["value"] for c in second.cookies() if c["name"] == COOKIE]
        assert cookie != minted  # two identities, one share
        with sqlite3.connect(capped.db) as conn:
            kept = [r[0] for r in conn.execute("SELECT browser FROM run_browsers")]
        assert len(kept) == 2 and all(k.startswith("h1:") and cookie not in k for k in kept)
        assert cookie.encode() not in capped.db.read_bytes()
    finally:
        first.close()
        second.close()
