"""The live view in chromium follows what happened to the runs, and never looks live when it is
not: a run removed from the run table leaves the run lines, the pictures and the curves; a
server that stops answering turns the lines and curves grey under a notice saying since when."""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlsplit

from playwright.sync_api import Page, expect

from harness.browser import curves_js, live, plots_js
from tests.browser.test_pictures_readable import rename_in_library
from tests.browser.test_train_page import button, field

PICTURE_TITLES = plots_js("return plots.map(el => el._fullLayout && el._fullLayout.title.text);")
CURVE_NAMES = curves_js(
    "return curves.length ? curves[0].series.slice(1).map(s => s.label).filter(l => !l.includes('(band')) : [];"
)


def test_a_removed_run_leaves_the_live_view_and_a_silent_server_is_said(server, page: Page):
    page.set_viewport_size({"width": 1400, "height": 1000})
    page.goto(server.url)
    field(page, "Episodes", "100000")
    page.get_by_role("button", name=re.compile("Start")).click()
    lines = live(page).locator(".run-line")
    expect(lines).to_have_count(2)
    page.wait_for_function(f"() => ({PICTURE_TITLES})().length === 2", timeout=30_000)

    button(page, "remove-q-").first.click()  # the Q-learning run: the button sits in the live fragment
    expect(lines).to_have_count(1)
    expect(lines.first).to_contain_text("Soft Q-learning")
    page.wait_for_function(
        f"() => {{ const t = ({PICTURE_TITLES})(); return t.length === 1 && t[0].startsWith('Soft'); }}",
        timeout=30_000,
    )
    assert page.evaluate(CURVE_NAMES) == ["Soft Q-learning β=1"]
    notice = live(page).locator("#stale")
    expect(notice).to_be_hidden()

    server.proc.kill()  # no answer any more
    expect(notice).to_be_visible(timeout=15_000)
    expect(notice).to_contain_text(re.compile(r"No answer from the server since \d"))
    assert live(page).locator("#runs").evaluate("el => getComputedStyle(el).opacity") == "0.45"


def test_a_rename_in_the_library_reaches_the_train_page_within_seconds(server, browser):
    """Renaming a training run in the library (another tab of the same user, the run's key in its
    link) renames it in the Train page's live line and, through the rerun the frame asks for, in
    its run table; the run table had kept the old name until its 30-s rerun."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    train = context.new_page()
    train.goto(server.url)
    field(train, "Episodes", "100000")
    train.get_by_role("button", name=re.compile("Start")).click()
    expect(live(train).locator(".run-line")).to_have_count(2)
    query = parse_qs(urlsplit(train.url).query)
    run_id = next(i for i in query["run"] if i.startswith("q-"))

    rename_in_library(context, server, train, run_id, "renamed in the library")

    expect(live(train).locator(".run-line .name").first).to_have_text("renamed in the library", timeout=10_000)
    expect(train.get_by_text(re.compile(r"^renamed in the library · CliffWalking-v1"))).to_be_visible(timeout=15_000)
    context.close()
