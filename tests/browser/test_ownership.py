"""Runs belong to the browser, not to the address bar (chromium): a browser's runs survive F5 on
every page and stay controllable; another browser given the same URL sees them read-only; no
request URL carries a capability; the identity cookie is HttpOnly and SameSite=Strict."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from playwright.sync_api import Browser, expect

from harness.browser import live
from tests.browser.test_train_page import button, field
from ui.identity import COOKIE
from ui.menu import MENU

PAGES = [path for entries in MENU.values() for path, _, _ in entries]
CAPABILITY_PARAMS = {"key", "token", "claim"}


def url_path(script: str) -> str:
    return "" if script == "app.py" else Path(script).stem


def query_names(url: str) -> set[str]:
    """Every query parameter name of ``url`` and of any URL nested in its values (a component
    frame's ``streamlitUrl``)."""
    names = set()
    for name, values in parse_qs(urlsplit(url).query).items():
        names.add(name)
        for value in values:
            if value.startswith("http"):
                names |= query_names(value)
    return names


def start_long_runs(page, server) -> list[str]:
    page.goto(server.url)
    field(page, "Episodes", "100000")
    field(page, "Seeds", "1")
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).locator(".run-line")).to_have_count(2, timeout=30_000)
    return parse_qs(urlsplit(page.url).query)["run"]


def test_runs_follow_the_browser_across_f5_on_every_page_and_no_url_carries_a_capability(server, browser: Browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    urls: list[str] = []
    context.on("request", lambda request: urls.append(request.url))
    page = context.new_page()
    page.set_default_timeout(30_000)
    run_ids = start_long_runs(page, server)
    assert len(run_ids) == 2

    for script in PAGES:  # another page, F5 there, then back to Train by the menu (no query string)
        page.goto(f"{server.url}/{url_path(script)}")
        expect(page.locator(".st-key-menu")).to_be_visible()
        page.reload()
        expect(page.locator(".st-key-menu")).to_be_visible()
        page.locator(".st-key-menu").get_by_role("link", name="Train and watch").click()
        expect(live(page).locator(".run-line")).to_have_count(2)
        expect(button(page, f"stop-{run_ids[0]}")).to_be_enabled()

    page.reload()  # F5 on the Train page itself, then control: Stop stops
    expect(live(page).locator(".run-line")).to_have_count(2)
    button(page, f"stop-{run_ids[0]}").click()
    expect(live(page).locator(".run-line").first).to_contain_text(re.compile(r"stopped · episode \d+"))

    second = browser.new_context(viewport={"width": 1400, "height": 1000})  # another browser, same URL
    second.on("request", lambda request: urls.append(request.url))
    friend = second.new_page()
    friend.set_default_timeout(30_000)
    friend.goto(page.url)
    expect(live(friend).locator(".run-line")).to_have_count(2)
    expect(button(friend, f"stop-{run_ids[1]}")).to_be_disabled()  # still running, read-only here
    expect(button(friend, f"pause-{run_ids[1]}")).to_be_disabled()
    expect(button(page, f"stop-{run_ids[1]}")).to_be_enabled()  # and still its owner's

    (cookie,) = [c for c in context.cookies() if c["name"] == COOKIE]
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and cookie["path"] == "/"
    assert len(cookie["value"]) == 32
    (other,) = [c for c in second.cookies() if c["name"] == COOKIE]
    assert other["value"] != cookie["value"]
    assert page.evaluate("document.cookie").find(cookie["value"]) == -1  # not readable by scripts
    ours = [u for u in urls if u.startswith(server.url)]
    assert len(ours) > 50 and any("/rlinf/feed" in u for u in ours)
    assert not [u for u in ours if cookie["value"] in u or other["value"] in u]
    assert not [u for u in ours if query_names(u) & CAPABILITY_PARAMS], [u for u in ours if "key=" in u][:3]
    assert {urlsplit(u).query for u in ours if urlsplit(u).path == "/rlinf/feed"} == {""}
    button(page, f"stop-{run_ids[1]}").click()
    second.close()
    context.close()


def test_the_run_library_stops_and_continues_this_browsers_runs_after_f5(server, browser: Browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.set_default_timeout(30_000)
    run_id = next(i for i in start_long_runs(page, server) if i.startswith("q-"))
    page.goto(f"{server.url}/library")
    page.reload()
    page.get_by_role("combobox", name="Selected runs").fill(run_id)
    page.get_by_role("option", name=re.compile(rf"· {re.escape(run_id)}$")).click()
    page.keyboard.press("Escape")
    page.get_by_role("button", name="Stop 1 of this browser's training run(s)").click()
    expect(page.get_by_text(f"Asked 1 run(s) to stop: {run_id}.")).to_be_visible()
    continue_ = page.get_by_role("button", name="Continue 1 interrupted/stopped/failed run(s)")
    expect(continue_).to_be_enabled()  # the run has stopped (saved): this browser may continue it
    continue_.click()
    expect(page.get_by_role("heading", name="Standard vs soft Q-learning, trained live")).to_be_visible()
    lines = live(page).locator(".run-line")
    expect(lines).to_have_count(2)
    # continued at full speed (the library's Continue): running, or already done
    q_line = lines.filter(has_text="Q-learning").filter(has_not_text="Soft")
    expect(q_line).to_contain_text(re.compile(r"(running|done) · episode"))
    expect(button(page, "stop-soft-").first).to_be_enabled()  # the other run: still this browser's

    stranger = browser.new_context(viewport={"width": 1400, "height": 1000}).new_page()
    stranger.goto(f"{server.url}/library")
    stranger.get_by_role("combobox", name="Selected runs").fill(run_id)
    stranger.get_by_role("option", name=re.compile(rf"· {re.escape(run_id)}$")).click()
    stranger.keyboard.press("Escape")
    expect(stranger.get_by_role("button", name="Stop 0 of this browser's training run(s)")).to_be_disabled()
    stranger.context.close()
    context.close()
