"""The Deep: multi-goal page in chromium against a real server: Start trains SAC and TD3 in the
background; the live curves (plotly charts in the live-figures frame) gain points every refresh,
the episode and trajectory counts grow, and Stop ends the run; a run whose tab closes stops
itself (the server's CPU time, from /proc, goes quiet). Loopback only."""

from __future__ import annotations

import os
import re
import time

import pytest
from playwright.sync_api import Page, expect

from harness.browser import plots_js

pytestmark = pytest.mark.deep
CURVE_POINTS = plots_js(
    "const c = plots.find(el => (el.layout.title.text || '').startsWith('Return per episode'));"
    " return c ? c._fullData.filter(t => t.fill === 'none').map(t => t.x.length) : [];"
)
PLANES = plots_js("return plots.filter(el => (el.layout.title.text || '').includes('rollouts from the start')).length;")
EPISODES = re.compile(r"(SAC|TD3): ([\d,]+) training episodes · trajectories drawn: (\d+)")
SAC_EPISODES = (
    "() => { const m = document.body.innerText.match(/SAC: ([\\d,]+) training episodes/);"
    " return m ? Number(m[1].replace(/,/g, '')) : -1; }"
)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of the process (all its threads) so far, from /proc."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_over(pid: int, seconds: float) -> float:
    before = cpu_seconds(pid)
    time.sleep(seconds)
    return cpu_seconds(pid) - before


def counts(page: Page) -> dict[str, tuple[int, int]]:
    """learner -> (training episodes so far, rollouts drawn), as the page says them."""
    text = page.inner_text("body")
    return {m[1]: (int(m[2].replace(",", "")), int(m[3])) for m in EPISODES.finditer(text)}


def test_start_draws_live_curves_and_growing_trajectories_then_stop(server, page: Page):
    page.goto(f"{server.url}/deep_multigoal")
    expect(page.get_by_role("heading", name="Deep: multi-goal")).to_be_visible()
    field = page.get_by_role("spinbutton", name="Env steps per seed", exact=True)
    field.fill("200000")  # long enough never to end by itself in this test
    field.press("Enter")
    page.get_by_role("button", name="Start", exact=True).click()
    # the first Start on a fresh server waits for the learners' compile (tens of seconds here)
    expect(page.get_by_text(re.compile(r"running · chunk [1-9]\d* of 1000"))).to_be_visible(timeout=240_000)
    page.wait_for_function(f"() => ({CURVE_POINTS})().length === 2 && ({PLANES})() === 2", timeout=30_000)
    first_points, first = page.evaluate(CURVE_POINTS), counts(page)
    assert set(first) == {"SAC", "TD3"} and all(drawn == 32 for _, drawn in first.values())  # 2 seeds × 16
    page.wait_for_function(f"() => Math.min(...({CURVE_POINTS})()) >= {max(first_points) + 3}", timeout=60_000)
    page.wait_for_function(f"() => ({SAC_EPISODES})() > {first['SAC'][0]}", timeout=30_000)  # more trained
    later = counts(page)
    assert all(later[a][0] > first[a][0] for a in first), (first, later)
    page.get_by_role("button", name="Stop", exact=True).click()
    said = page.get_by_text(re.compile(r"stopped · chunk \d+ of 1000 .* stopped by you"))
    expect(said).to_be_visible(timeout=30_000)
    chunks = int(re.search(r"chunk (\d+) of", said.inner_text())[1])
    # the frame draws the last figures it was sent (a loaded browser can lag the words by a few refreshes)
    page.wait_for_function(f"() => ({CURVE_POINTS})().every(n => n === {chunks})", timeout=30_000)
    page.wait_for_timeout(2_500)  # and no more points come once stopped
    assert page.evaluate(CURVE_POINTS) == [chunks, chunks]
    expect(page.get_by_role("button", name="Start", exact=True)).to_be_enabled()
    assert page.locator("[data-testid='stException']").count() == 0

    # Started again (compiled now), then its tab closes: nobody asks for its snapshots, it stops.
    page.get_by_role("button", name="Start", exact=True).click()
    expect(page.get_by_text(re.compile(r"running · chunk [1-9]\d* of 1000"))).to_be_visible(timeout=60_000)
    pid = server.proc.pid
    busy = cpu_over(pid, 2.0)
    assert busy > 0.3, f"the run should be training: {busy:.2f} CPU s in 2 s"
    page.close()
    deadline, calm = time.monotonic() + 60.0, 0  # the run's idle timeout is 15 s
    while calm < 3 and time.monotonic() < deadline:
        calm = calm + 1 if cpu_over(pid, 1.0) < max(0.05, busy / 20) else 0
    assert calm == 3, f"still training a minute after its tab closed ({busy:.2f} CPU s in 2 s before)"
