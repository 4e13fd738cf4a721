"""Every number and text field of every page shows its error at once, in its label's words, with
the server's cores kept busy: out of range, not a number, empty; each typed and the page's button
clicked at once (the field's commit and the click reach the server together) shows exactly one
error line naming the field as the page does (β, γ, ε: not beta) and what it allows, and starts
nothing. A number field cleared is empty, never a silent 0 (ui.number_fields).

The load is two busy-loop processes (this machine's two cores) for the test's duration only."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest
from playwright.sync_api import Page, expect

from harness.browser import settled
from harness.server import Server
from rlinf.core.config import MAX_STEP_CAP, RANGES
from rlinf.store.runstore import RunStore

pytestmark = pytest.mark.slow
WAIT_MS = 20_000
"""A bounded wait for each page run under the load (not a timing assertion)."""
DRAW_MS = 90_000
"""A bounded wait for a page's first draw under the load (its first visit imports and builds)."""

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
    try:
        expect(errors(page)).to_have_count(1, timeout=WAIT_MS)
        expect(errors(page).first).to_contain_text(name, timeout=WAIT_MS)
        expect(errors(page).first).to_contain_text(words, timeout=WAIT_MS)
    except AssertionError as exc:
        raise AssertionError(f"{name!r} in {words!r}: the page shows {errors(page).all_inner_texts()}") from exc


BETAS = RANGES["beta"]
PAGE_CASES = {  # page: (its button's key or None, [(label, name in messages, range words, out-of-range value)])
    "beta_sweep": (
        "sweep-run",
        [
            ("β grid (comma-separated)", "β", BETAS, "1e6"),
            ("Seeds", "seeds", "1..1,000", "5000"),
            ("Episodes", "episodes", "1..1,000,000", "0"),
            ("γ", "γ", "[0, 1]", "-0.5"),
            ("Step cap (0 = env's, else 10,000)", "step cap", f"0..{MAX_STEP_CAP:,}", "2.5"),
        ],
    ),
    "dp_steps": (None, [("β (reward scale)", "β", BETAS, "1e6"), ("γ (discount)", "γ", "[0, 1]", "1.5")]),
    "finetune": (
        "ft-pretrain-run",
        [
            ("Seeds per block", "seeds", "1..1,000", "0"),
            ("Pretraining episodes", "pretraining episodes", "1..1,000,000", "0"),
            ("Fine-tuning episodes", "fine-tuning episodes", "1..1,000,000", "0"),
            ("β of the soft agents", "β", BETAS, "0"),
            ("ε while fine-tuning", "ε", "[0, 1]", "2"),
            ("Threshold (fraction of own optimum)", "threshold", "(0, 1]", "0"),
            ("Held for (evaluations)", "held for", "1..1,000,000", "0.5"),
            ("Seed blocks (replicates)", "seed blocks", "1..8", "9"),
        ],
    ),
    "inference": (
        None,
        [
            ("Rollouts per policy", "rollouts per policy", "10..5,000", "0"),
            ("Rollout step cap", "rollout step cap", "10..10,000", "1e5"),
        ],
    ),
    "multigoal": (
        "mg-run",
        [
            ("Seeds", "seeds", "1..1,000", "0"),
            ("Training episodes", "training episodes", "1..1,000,000", "0"),
            ("β of the soft agent", "β", BETAS, "1e6"),
            ("Rollouts per seed", "rollouts", "1..1,000,000", "0"),
            ("Perturb each goal's reward by ± (0: exact ties)", "perturbation", "[0, 10)", "-1"),
        ],
    ),
    "robustness": (
        "robust-run",
        [
            ("Soft Q's β (at most 3)", "β", BETAS, "1e6"),
            ("Seeds per block", "seeds per block", "6..10", "5"),
            ("Blocks", "blocks", "1..3", "0"),
        ],
    ),
}
STARTED = '[data-testid="stProgress"], [data-testid="stSpinner"]'
"""What a page shows while it trains or computes: never with a bad value."""


def _field(page: Page, label: str):
    """The number or text field labelled ``label``, once the page has drawn it."""
    box = page.get_by_role("spinbutton", name=label, exact=True).or_(
        page.get_by_role("textbox", name=label, exact=True)
    )
    box.wait_for(timeout=DRAW_MS)
    return box


def _walk(page: Page, button: str | None, cases: list) -> None:
    """Each field of ``cases`` given a bad value, letters and nothing, then its value back."""
    for label, name, words, bad in cases:
        box = _field(page, label)
        expect(box).not_to_have_value("", timeout=WAIT_MS)  # drawn with the page's default
        good = box.input_value()
        number = box.get_attribute("type") == "number"
        for typed, expected in ((bad, name), ("abc", name), ("", name)):
            box.fill("")
            box.press_sequentially(typed)  # letters never reach a number field: it is left empty, as cleared
            pressed = page.locator(f".st-key-{button} button") if button else None
            if pressed is not None and pressed.count():  # no blur first: the commit and the click arrive together
                pressed.click(force=True)  # (a button disabled by the last error ignores the click)
            else:  # a page without a button, or one that hides it while a value is bad
                box.press("Tab")
            _check(page, expected, words)
            expect(page.locator(STARTED)).to_have_count(0)
            if number and typed != bad:
                expect(errors(page).first).to_contain_text(f"{name} is empty", timeout=WAIT_MS)
        box.fill(good)
        box.press("Tab")
        expect(errors(page), f"{label} = {good}: {errors(page).all_inner_texts()}").to_have_count(0, timeout=WAIT_MS)


TRAIN_TOOLS = [  # the Train page's sections with fields: title, its button's key or None, cases
    ("Curve options", None, [("Show the last N episodes (0 = all)", "last N episodes", "0..1,000,000", "-1")]),
    (
        "Tweak a running run (β, ε, α, speed)",
        "tweak-apply",
        [("β", "β", BETAS, "1e6"), ("ε (constant from now)", "ε", "[0, 1]", "2"), ("α", "α", "(0, 1]", "5")],
    ),
    (
        "Edit the world while it learns",
        "edit-apply",
        [("Row", "row", "0..3", "7"), ("Column", "column", "0..11", "12")],
    ),
    ("Watch the agent", None, [("Episode seed", "episode seed", "0..10,000", "-1")]),
]


def _walk_train_tools(page: Page, url: str) -> None:
    """The fields beside a running run (a soft one, so that its β can be tweaked, at 1 episode/s)."""
    page.goto(url)
    page.get_by_role("button", name="Remove Q-learning", exact=True).click()
    page.locator(".st-key-speed").get_by_role("slider").press("Home")
    expect(page.get_by_text("Speed 1 episodes/s")).to_be_visible(timeout=WAIT_MS)
    page.locator(".st-key-start button").click()
    expect(page.get_by_role("button", name="Stop run Soft Q-learning β=1", exact=True)).to_be_enabled(timeout=WAIT_MS)
    for title, button, cases in TRAIN_TOOLS:
        page.get_by_text(title, exact=True).click()
        _walk(page, button, cases)
    expect(page.locator('[data-testid="stAlertContentSuccess"]')).to_have_count(0)  # no tweak or edit applied


def test_every_field_on_every_page_shows_its_error_under_load(server: Server, page: Page, busy) -> None:
    for path, (button, cases) in PAGE_CASES.items():
        page.goto(f"{server.url}/{path}")
        settled(page, WAIT_MS)
        _walk(page, button, cases)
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
    _walk_train_tools(page, server.url)
