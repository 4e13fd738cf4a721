"""Every field of the Train page's form shows its error at once, in its label's words, with the
server's cores kept busy: out of range, not a number, empty; each typed and Start clicked at
once (the field's commit and the click reach the server together) shows exactly one error line
naming the field and what it allows, and starts nothing.

The load is two busy-loop processes (this machine's two cores) for the test's duration only."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest
from playwright.sync_api import Page, expect

from harness.server import Server
from rlinf.store.runstore import RunStore

pytestmark = pytest.mark.slow
WAIT_MS = 20_000
"""A bounded wait for each page run under the load (not a timing assertion)."""

NUMBER_CASES = [  # label, name in messages, range words, out-of-range value, a valid value
    ("α (step size)", "α", "(0, 1]", "5", "0.8"),
    ("γ (discount)", "γ", "[0, 1]", "-0.5", "0.95"),
    ("ε start", "ε start", "[0, 1]", "1.5", "0.9"),
    ("ε end", "ε end", "[0, 1]", "-1", "0.1"),
    ("ε decay / episode", "ε decay", "a finite number ≥ 0", "-0.1", "0.001"),  # ">=" as drawn
    ("Step cap (0 = env default)", "step cap", "1..1,000,000,000", "2.5", "0"),
    ("First seed", "first seed", "0..4611686018427387904", "-1", "0"),
]
TEXT_CASES = [
    ("Seeds", "seeds", "1..1,000", "5000", "5"),
    ("Episodes", "episodes", "1..1,000,000", "0", "1000"),
    ("β for soft Q", "β", "[0.001, 10000]", "1e6", "1"),
]


@pytest.fixture
def busy() -> Iterator[None]:
    """Both cores busy for the test (bounded: the processes die with it)."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def errors(page: Page):
    return page.locator('[data-testid="stAlertContentError"]')


def _check(page: Page, name: str, words: str) -> None:
    """Exactly one error line, naming the field and its range (bounded waits only)."""
    expect(errors(page)).to_have_count(1, timeout=WAIT_MS)
    expect(errors(page).first).to_contain_text(name, timeout=WAIT_MS)
    expect(errors(page).first).to_contain_text(words, timeout=WAIT_MS)


def test_every_field_of_the_train_form_shows_its_error_under_load(server: Server, page: Page, busy) -> None:
    page.goto(server.url)
    page.get_by_text("More settings").click()
    start = page.locator(".st-key-start button")
    for label, name, words, bad, good in NUMBER_CASES:
        box = page.get_by_role("spinbutton", name=label, exact=True)
        for typed, expected in ((bad, f"{name} must be"), ("abc", f"{name} is empty")):
            box.fill("")
            box.press_sequentially(typed)  # letters never reach a number field: it is left empty, as cleared
            start.click()  # no blur first: the commit and the click arrive together
            _check(page, expected, words)
        box.fill(good)
        box.press("Tab")
        expect(errors(page)).to_have_count(0, timeout=WAIT_MS)
    for label, name, words, bad, good in TEXT_CASES:
        box = page.get_by_role("textbox", name=label, exact=True)
        for typed, expected in ((bad, f"{name} must be"), ("abc", "abc"), ("", name)):
            box.fill(typed)
            start.click()
            _check(page, expected, words)
        box.fill(good)
        box.press("Tab")
        expect(errors(page)).to_have_count(0, timeout=WAIT_MS)
    with RunStore(server.db) as store:
        assert store.list_runs() == []  # nothing started
