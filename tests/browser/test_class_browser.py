"""The Class view in chromium with two browsers: each plays two episodes on the Play page, opts in
on the Class page, and each then counts both players; one opting out leaves one."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.test_play_browser import KEYS, stored_sets

pytestmark = pytest.mark.slow  # two browsers, four played episodes: about 85 s

WAIT = 60_000
"""ms: a cold server compiles its kernels on the first page."""


def play_two_episodes(page: Page, server) -> None:
    page.goto(f"{server.url}/play")
    board = page.frame_locator("iframe[title='ui.play_grid.play_grid']").locator("#board")
    expect(board.locator(".cell")).to_have_count(48, timeout=WAIT)
    board.click()
    for episode in range(2):
        expect(board).to_have_attribute("data-state", "36", timeout=WAIT)
        for key in KEYS:
            board.press(key)
        expect(page.get_by_text(re.compile(f"Kept episode {episode} in set"))).to_be_visible(timeout=WAIT)


def share(page: Page, server) -> None:
    page.goto(f"{server.url}/class_view")
    page.get_by_text("Share my demonstrations with the class (anonymous)").click()


def test_two_browsers_share_and_the_class_counts_both(server, browser: Browser):
    pages = []
    for _ in range(2):
        context = browser.new_context(viewport={"width": 1400, "height": 1200})
        page = context.new_page()
        page.set_default_timeout(60_000)
        play_two_episodes(page, server)
        pages.append(page)
    assert len({r.owner for r, _ in stored_sets(server.db)}) == 2
    first, second = pages
    share(first, server)
    expect(first.get_by_text(re.compile(r"Over \d of 1 player favouring"))).to_be_visible(timeout=WAIT)
    share(second, server)
    expect(second.get_by_text(re.compile(r"Over \d of 2 players favouring"))).to_be_visible(timeout=WAIT)
    first.reload()
    expect(first.get_by_text(re.compile(r"Over \d of 2 players favouring"))).to_be_visible(timeout=WAIT)
    second.get_by_text("Share my demonstrations with the class (anonymous)").click()  # opt out
    expect(second.get_by_text(re.compile(r"Over \d of 1 player favouring"))).to_be_visible(timeout=WAIT)
    for page in pages:
        page.context.close()
