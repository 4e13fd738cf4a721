"""Live charts are updated in place, in chromium: the same chart nodes take each refresh (no
new chart per tick), their data moves on, and a zoom the user made survives the refresh."""

from __future__ import annotations

import re

from conftest import plots_js
from playwright.sync_api import Page, expect

TAG_ALL = plots_js("plots.forEach(el => { el.__rlinfTag = true; }); return plots.length;")
UNTAGGED = plots_js("return plots.filter(el => !el.__rlinfTag).length;")
LAST_X = plots_js(
    """const el = plots[0], last = t => ((t.x || []).length ? t.x[t.x.length - 1] : 0);
       return el && el._fullData ? Math.max(...el._fullData.map(last)) : -1;"""
)
ZOOM = plots_js(
    """const el = plots[0];
       return el.ownerDocument.defaultView.Plotly.relayout(el, {'xaxis.range': [0, 5]}).then(() => true);"""
)
X_RANGE = plots_js("return plots[0]._fullLayout.xaxis.range;")
PICTURES = plots_js("return JSON.stringify(plots.slice(3).map(el => el._fullData.find(t => t.z).z));")  # V per run


def test_curves_and_pictures_update_in_place_and_keep_the_zoom(server, page: Page):
    page.goto(server.url)
    page.get_by_role("button", name="Start").click()  # the default pair, 50 episodes/s: 20 s of training
    expect(page.get_by_text(re.compile(r"running · episode [1-9]\d*/1000")).first).to_be_visible(timeout=30_000)
    page.wait_for_function(plots_js("return plots.length >= 5;"), timeout=30_000)  # 3 curves, 2 pictures
    charts = page.evaluate(TAG_ALL)
    first_x, first_pictures = page.evaluate(LAST_X), page.evaluate(PICTURES)
    assert page.evaluate(ZOOM)
    # Several refreshes of the curves (about one a second) and at least one of the pictures (every 3 s).
    page.wait_for_function(f"() => ({LAST_X})() >= {first_x} + 150", timeout=30_000)
    page.wait_for_timeout(3500)
    assert page.evaluate(plots_js("return plots.length;")) == charts
    assert page.evaluate(UNTAGGED) == 0  # no chart node was replaced
    assert page.evaluate(X_RANGE) == [0, 5]  # the user's zoom outlived the refreshes
    assert page.evaluate(PICTURES) != first_pictures  # the pictures show what was learned since
    assert page.locator("[data-testid='stException']").count() == 0
