"""An in-page job stops with its tab: a β sweep that would train for minutes stops within about a
second of its tab closing, in the middle of a configuration (a real server and chromium; the
server's CPU time, read from /proc, says whether anything still trains)."""

from __future__ import annotations

import os
import time

from playwright.sync_api import Browser, expect

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of the process (all its threads) so far."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def cpu_over(pid: int, seconds: float) -> float:
    """CPU seconds the process spends in the next ``seconds`` of wall time."""
    before = cpu_seconds(pid)
    time.sleep(seconds)
    return cpu_seconds(pid) - before


def test_a_sweep_stops_within_a_second_of_its_tab_closing(server, browser: Browser) -> None:
    context = browser.new_context(viewport={"width": 1400, "height": 1800})
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.goto(f"{server.url}/beta_sweep")
    expect(page.get_by_role("heading", name="β sweep")).to_be_visible()
    grid = page.get_by_role("textbox", name="β grid (comma-separated)")
    grid.fill("0.001")
    grid.press("Enter")
    for label, value in (("Seeds", "1000"), ("Episodes", "20000")):
        field = page.get_by_role("spinbutton", name=label, exact=True)
        field.fill(value)
        field.press("Enter")
    time.sleep(1.0)
    page.get_by_role("button", name="Run the sweep").click()
    expect(page.get_by_test_id("stProgress")).to_be_visible(timeout=30_000)
    busy, deadline = 0.0, time.monotonic() + 30  # into the first configuration: it takes minutes
    while busy <= 0.15 and time.monotonic() < deadline:  # on a loaded machine the server may wait for a core
        busy = cpu_over(server.proc.pid, 2.0)
    shown = " ".join(page.inner_text("body").split())[-300:]
    assert busy > 0.15, f"the sweep should be training: {busy:.2f} CPU s in 2 s; the page says {shown}"
    context.close()  # the tab goes: its websocket closes
    time.sleep(1.5)
    after = cpu_over(server.proc.pid, 2.0)
    # the share of a core the server gets depends on the machine's load: compare with its own busy rate
    assert after < max(0.1, busy / 4), f"still training after its tab closed: {after:.2f} CPU s in 2 s (was {busy:.2f})"
