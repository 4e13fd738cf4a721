"""Live charts are updated in place, in chromium: the same chart nodes take each refresh (no
new chart per tick), their data moves on, and a zoom the user made survives the refresh. The
curves are canvas charts fed by the live feed (ui.live_feed), the pictures Plotly charts."""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from harness.browser import curves_js, live, plots_js

TAG_PLOTS = plots_js("plots.forEach(el => { el.__rlinfTag = true; }); return plots.length;")
TAG_ALL = curves_js("curves.forEach(u => { u.root.__rlinfTag = true; }); return curves.length + (" + TAG_PLOTS + ")();")
UNTAGGED = curves_js(
    "return curves.filter(u => !u.root.__rlinfTag).length + ("
    + plots_js("return plots.filter(el => !el.__rlinfTag).length;")
    + ")();"
)
COUNT = curves_js("return curves.length + (" + plots_js("return plots.length;") + ")();")
LAST_X = curves_js("const x = curves.length ? curves[0].data[0] : []; return x.length ? x[x.length - 1] : -1;")
X_RANGE = curves_js("return [curves[0].scales.x.min, curves[0].scales.x.max];")
PICTURES = plots_js("return JSON.stringify(plots.map(el => el._fullData.find(t => t.z).z));")  # V per run


def test_curves_and_pictures_update_in_place_and_keep_the_zoom(server, page: Page):
    page.set_viewport_size({"width": 1400, "height": 1000})
    page.goto(server.url)
    page.get_by_role("button", name="Start").click()  # the default pair, 50 episodes/s: 20 s of training
    expect(live(page).get_by_text(re.compile(r"running · episode [1-9]\d*/1000")).first).to_be_visible(timeout=30_000)
    page.wait_for_function(f"() => ({COUNT})() >= 5", timeout=30_000)  # 3 curves, 2 pictures
    charts = page.evaluate(TAG_ALL)
    first_x, first_pictures = page.evaluate(LAST_X), page.evaluate(PICTURES)
    # The user drags across the return chart: it zooms in on those episodes.
    over = live(page).locator(".u-over").first
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 0.2 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.4 * box["width"], y, steps=5)
    page.mouse.up()
    zoom = page.evaluate(X_RANGE)
    assert 0 < zoom[0] < zoom[1] < page.evaluate(LAST_X), zoom  # inside the data drawn (it grows meanwhile)
    # Several refreshes of the curves (about one a second) and at least one of the pictures (every 15 s).
    page.wait_for_function(f"() => ({LAST_X})() >= {first_x} + 150", timeout=30_000)
    page.wait_for_function(f"() => ({PICTURES})() !== {first_pictures!r}", timeout=60_000)
    assert page.evaluate(COUNT) == charts
    assert page.evaluate(UNTAGGED) == 0  # no chart node was replaced
    assert page.evaluate(X_RANGE) == zoom  # the user's zoom outlived the refreshes
    assert page.locator("[data-testid='stException']").count() == 0


FRAME = ".st-key-curves iframe"
LIVE_FRAME = f"document.querySelector('{FRAME}')"
FRAMES = """() => [...document.querySelectorAll('iframe')].map(f => ({
    key: (f.closest('[class*="st-key-"]').className.match(/st-key-(\\S+)/) || [])[1],
    plotly: !!f.contentWindow.Plotly,
    fetched: f.contentWindow.performance.getEntriesByType('resource')
        .filter(e => e.name.endsWith('/plotly.min.js')).length,
}))"""
"""Each frame of the page: its element's key, whether Plotly is loaded in it and how often it fetched plotly.min.js."""


def test_the_live_frame_is_loaded_with_the_page_and_never_fetches_plotly(server, page: Page):
    page.goto(server.url)
    expect(page.get_by_text("No runs yet")).to_be_visible()
    page.wait_for_function(f"() => {{ const f = {LIVE_FRAME}; return f && f.contentWindow.StreamChart; }}")
    page.evaluate(f"() => {{ {LIVE_FRAME}.__rlinfTag = true; }}")
    assert page.locator(FRAME).bounding_box()["height"] == 0  # loaded, not seen
    page.get_by_role("button", name="Start").click()
    page.wait_for_function(f"() => ({COUNT})() >= 5", timeout=30_000)  # 3 curves, 2 pictures (Plotly)
    # the first Start handed its runs to the frame the page loaded: the same node, no new frame
    assert page.evaluate(f"() => {LIVE_FRAME}.__rlinfTag") is True
    frames = page.evaluate(FRAMES)
    assert {"key": "curves", "plotly": False, "fetched": 0} in frames  # canvas charts only
    assert [(f["key"], f["plotly"], f["fetched"]) for f in frames if f["key"] != "curves"] == [("pictures-v", True, 1)]
