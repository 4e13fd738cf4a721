"""Every page of the menu reads well at 1400 × 900 and on a 390 × 844 phone (issue 33), in a
real chromium against one real server: no text a user needs is cut by its box (labels, buttons,
selected options, run lines, table cells, axis ticks: harness.reading), no drawn number carries a
hyphen-minus, a study preset's caption survives a reload, and a page's job that takes longer
than a second shows a progress bar while it trains. One server for the module; each page is
looked at in one tab, widened and narrowed in place (a reload would start a new session and
drop the page's results)."""

from __future__ import annotations

import re
import time

import pytest
from playwright.sync_api import Browser, Page, expect

from harness import reading
from harness.browser import live, settled
from ui.menu import MENU

WIDTHS = ((1400, 900), (390, 844))
PATHS = [("" if s == "app.py" else s.removeprefix("pages/").removesuffix(".py")) for e in MENU.values() for s, *_ in e]
STUDY_PAGES = [p for p in PATHS if p]
BUTTONS = {  # the button that fills a page with its results, text that says they are in, and
    # whether it starts a job (a training); the solvers' jump only redraws the page at its last sweep
    "beta_sweep": ("Run the sweep", re.compile(r"Download the sweep CSV"), True),
    "dp_steps": ("Jump to convergence", re.compile(r"converged at sweep"), False),
    "multigoal": ("Train hard and soft agents", re.compile(r"Download rollouts CSV"), True),
    "finetune": ("2 · Fine-tune on the variant", re.compile(r"Download fine-tuning CSV"), True),
    "robustness": ("Run the study", re.compile(r"Download the robustness CSV"), True),
}
FIELDS = {  # a job sure to train for more than a second: its bar is asserted, not its clock
    # (click-to-results also counts drawing the results, which can outlast a warm, quick job)
    "beta_sweep": [("Seeds", "6")],
    "multigoal": [("Training episodes", "3000")],
}
WATCH_PROGRESS = """() => { window.rlinfSawProgress = false; window.rlinfJobStart = performance.now();
    const seen = () => { if (document.querySelector('[data-testid=stProgress]')) window.rlinfSawProgress = true; };
    new MutationObserver(seen).observe(document.body, { childList: true, subtree: true }); seen(); }"""
"""Remember whether a progress bar ever showed from now on (a bar may come and go between polls)."""


def findings(page: Page) -> list[str]:
    """What the probes found cut or hyphenated on the page as it is drawn now."""
    probes = ("CLIPPED", "AXES_CUT", "HYPHENS")
    return [f"{name}: {f}" for name in probes for f in page.evaluate(getattr(reading, name))]


def at_both_widths(page: Page, wait_drawn) -> list[str]:
    """The probes' findings at each width, the page redrawn for it (charts resize, columns stack)."""
    out = []
    for width, height in WIDTHS:
        page.set_viewport_size({"width": width, "height": height})
        settled(page)
        wait_drawn()
        out += [f"{width} px · {f}" for f in findings(page)]
    return out


def plots_drawn(page: Page, settle_s: float = 1.5) -> None:
    """Plotly charts finish their resize redraw after the script run (no attribute marks it)."""
    page.wait_for_function(
        """() => [...document.querySelectorAll('.js-plotly-plot')].every(p => p.querySelector('.main-svg'))"""
    )
    time.sleep(settle_s)


@pytest.fixture()
def tab(browser: Browser):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    page.set_default_timeout(60_000)
    yield page
    context.close()


def test_the_train_page_reads_well_and_keeps_its_preset_caption_on_f5(shared_server, tab: Page):
    tab.goto(shared_server.url)
    expect(tab.get_by_text("New runs")).to_be_visible(timeout=60_000)  # a fresh server's first page, on a busy box
    tab.get_by_role("slider").press("End")  # speed: max, the preset trains in seconds
    tab.get_by_role("button", name=re.compile(r"Run Fig\. 3\.4")).click()
    expect(live(tab).get_by_text("done · episode 1000/1000")).to_have_count(2, timeout=120_000)
    caption = tab.get_by_text(re.compile(r"Fig\. 3\.4: The study reports soft Q-learning doing worse"))
    expect(caption).to_be_visible(timeout=30_000)
    # the caption refreshes every 3 s: the runs may be done before it stops saying "so far"
    expect(caption).not_to_have_text(re.compile("so far"), timeout=30_000)
    before = caption.inner_text()

    def drawn() -> None:
        live(tab).locator(".uplot").first.wait_for()
        tab.frame_locator(".st-key-pictures iframe").locator(".main-svg").first.wait_for()
        time.sleep(1.5)  # the canvas charts and pictures resize to the new width

    found = at_both_widths(tab, drawn)
    # the run row's icons (pause, stop, delete, share) on one line at 1400 px
    tab.set_viewport_size({"width": 1400, "height": 900})
    settled(tab)
    rows = tab.locator("[class*='st-key-oneline-']")
    assert rows.count() == 2
    for i in range(rows.count()):
        tops = rows.nth(i).evaluate("r => [...r.children].map(c => Math.round(c.getBoundingClientRect().top))")
        assert len(set(tops)) == 1, f"run row {i}'s icons wrap onto {len(set(tops))} lines: tops {tops}"

    tab.reload()  # F5: a new session, the same browser
    expect(live(tab).get_by_text("done · episode 1000/1000")).to_have_count(2, timeout=60_000)
    expect(caption).to_be_visible(timeout=30_000)
    assert caption.inner_text() == before  # the same runs' figures, not a new measurement
    assert not found, "\n".join(found)


@pytest.mark.parametrize("path", STUDY_PAGES)
def test_a_study_page_reads_well_at_1400_and_390(shared_server, tab: Page, path: str):
    tab.goto(f"{shared_server.url}/{path}")
    tab.get_by_role("heading").first.wait_for()
    settled(tab)
    if path in BUTTONS:
        button, done, job = BUTTONS[path]
        for label, value in FIELDS.get(path, []):
            field = tab.get_by_role("spinbutton", name=label, exact=True)
            field.fill(value)
            field.press("Enter")
            settled(tab)
        tab.evaluate(WATCH_PROGRESS)
        t0 = time.monotonic()
        tab.get_by_role("button", name=button).click()
        tab.get_by_text(done).filter(visible=True).first.wait_for(timeout=120_000)
        took, saw = time.monotonic() - t0, tab.evaluate("() => window.rlinfSawProgress")
        assert saw or not job, f"{button!r} trained for {took:.1f} s with no progress bar"
    assert tab.locator("[data-testid='stException']").count() == 0
    found = at_both_widths(tab, lambda: plots_drawn(tab))
    assert not found, "\n".join(found)
