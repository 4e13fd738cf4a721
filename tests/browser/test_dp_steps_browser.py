"""The "Watch the solvers" page in a real browser: play the slippery cliff at β = 10 sweep by
sweep, pause, and jump to the fixed point solve reaches."""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from rlinf.core.exact import solve
from rlinf.core.mdp import compile_env


def sweep_text(page: Page):
    return page.get_by_text(re.compile(r"^Sweep \d+ of \d+ computed"))


def test_play_pause_and_jump_on_the_slippery_cliff(shared_server, page: Page):
    mdp = compile_env("CliffWalkingSlippery-v1")
    total = max(solve(mdp, m, beta=10.0, gamma=0.95).iterations for m in ("hard", "soft", "posterior"))
    page.goto(f"{shared_server.url}/dp_steps")
    expect(page.get_by_role("heading", name="Watch the solvers, sweep by sweep")).to_be_visible()
    expect(sweep_text(page)).to_have_text("Sweep 0 of 0 computed — V_0, no policy yet: press Step or Play.")
    page.get_by_role("button", name="Play").click()
    expect(sweep_text(page)).to_have_text(re.compile(r"^Sweep ([3-9]|\d\d+) of"), timeout=30_000)
    page.get_by_role("button", name="Pause").click()
    expect(page.get_by_role("button", name="Play")).to_be_visible()
    paused = sweep_text(page).inner_text()
    page.wait_for_timeout(1500)  # a paused page does not tick
    assert sweep_text(page).inner_text() == paused
    k = int(paused.split()[1])
    page.get_by_role("button", name="Step one sweep").click()
    expect(sweep_text(page)).to_have_text(f"Sweep {k + 1} of {k + 1} computed")
    page.get_by_role("button", name="Jump to convergence").click()
    expect(sweep_text(page)).to_have_text(f"Sweep {total} of {total} computed")
    expect(page.get_by_text(re.compile(r"converged at sweep \d+"))).to_have_count(3)
    assert page.locator("[data-testid='stException']").count() == 0
