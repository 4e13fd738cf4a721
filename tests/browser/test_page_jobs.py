"""An in-page job stops with its tab: a training that would run for minutes (a β sweep, the
multi-goal agents, a pretraining, a fine-tuning, a robustness study) stops soon after its tab
closes, in the middle of a training (a real server and chromium; the server's CPU time, read
from /proc, says whether anything still trains: the test waits for it to go idle and stay idle,
with a deadline; how soon it stops is bench/stop_latency.py's figure)."""

from __future__ import annotations

import os
import time

import pytest
from playwright.sync_api import Browser, Page, expect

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


def fill(page: Page, role: str, label: str, value: str) -> None:
    field = page.get_by_role(role, name=label, exact=True)
    field.fill(value)
    field.press("Enter")


# (page, heading, [(role, label, value)], button, a word of the progress bar once the long part trains)
JOBS = {
    "sweep": (
        "beta_sweep",
        "β sweep",
        [
            ("textbox", "β grid (comma-separated)", "0.001"),
            ("spinbutton", "Seeds", "1000"),
            ("spinbutton", "Episodes", "20000"),
        ],
        "Run the sweep",
        "configurations",
    ),
    "multigoal": (
        "multigoal",
        "Multi-goal exploration",
        [("spinbutton", "Seeds", "1000"), ("spinbutton", "Training episodes", "20000")],
        "Train hard and soft agents",
        "training Q-learning and soft Q",
    ),
    "pretraining": (
        "finetune",
        "Fine-tuning pretrained policies",
        [("spinbutton", "Seeds per block", "400"), ("spinbutton", "Pretraining episodes", "20000")],
        "1 · Pretrain",
        "Pretraining on MultiGoal",
    ),
    "fine-tuning": (
        "finetune",
        "Fine-tuning pretrained policies",
        [("spinbutton", "Fine-tuning episodes", "200000")],
        "2 · Fine-tune on the variant",
        "fine-tuning",
    ),
    "robustness": (
        "robustness",
        "Robustness: does soft optimality lose less when the world changes?",
        [("textbox", "Soft Q's β (at most 3)", "0.001"), ("spinbutton", "Seeds per block", "10")],
        "Run the study",
        "learners",
    ),
}


DEADLINE_S = 30.0
"""Seconds after the tab closes by which the server must be idle. The stop takes 0.1-0.3 s in most
closes, but hearing of the closed tab takes the server's own threads, which a loaded machine
starves, and the first job of a fresh server is heard seconds late (0.2-3.5 s measured by
bench/stop_latency.py and in instrumented runs at load 4-12; one run of five at load 8 went past
10 s): this deadline only tells a job that stops from one that trains on for minutes."""
WINDOW_S = 0.25


def idle_after(pid: int, busy: float, deadline: float) -> float | None:
    """Seconds until the server spends two windows in a row at under a quarter of its busy rate
    (and at most 0.0125 CPU s a window when that is higher), or None if not before ``deadline``."""
    quiet, t0, calm = max(0.0125, busy / 2.0 * WINDOW_S / 4), time.monotonic(), 0
    while time.monotonic() - t0 < deadline:
        calm = calm + 1 if cpu_over(pid, WINDOW_S) < quiet else 0
        if calm == 2:
            return time.monotonic() - t0 - 2 * WINDOW_S
    return None


@pytest.mark.parametrize("job", JOBS)
def test_a_page_job_stops_soon_after_its_tab_closes(shared_server, browser: Browser, job: str) -> None:
    path, heading, fields, button, training = JOBS[job]
    context = browser.new_context(viewport={"width": 1400, "height": 1800})
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.goto(f"{shared_server.url}/{path}")
    expect(page.get_by_role("heading", name=heading)).to_be_visible()
    for role, label, value in fields:
        fill(page, role, label, value)
    time.sleep(1.0)
    page.get_by_role("button", name=button).click()
    expect(page.get_by_test_id("stProgress").filter(has_text=training)).to_be_visible(timeout=30_000)
    busy, deadline = 0.0, time.monotonic() + 30  # into the long training: it takes minutes
    while busy <= 0.15 and time.monotonic() < deadline:  # on a loaded machine the server may wait for a core
        busy = cpu_over(shared_server.proc.pid, 2.0)
    shown = " ".join(page.inner_text("body").split())[-300:]
    assert busy > 0.15, f"the {job} should be training: {busy:.2f} CPU s in 2 s; the page says {shown}"
    context.close()  # the tab goes: its websocket closes
    idle = idle_after(shared_server.proc.pid, busy, DEADLINE_S)
    assert idle is not None, f"{job} still training {DEADLINE_S} s after its tab closed (was {busy:.2f} CPU s in 2 s)"
    after = cpu_over(shared_server.proc.pid, 2.0)
    # the share of a core the server gets depends on the machine's load: compare with its own busy rate
    assert after < max(0.1, busy / 4), (
        f"{job} still training after its tab closed: {after:.2f} CPU s in 2 s (was {busy:.2f})"
    )
