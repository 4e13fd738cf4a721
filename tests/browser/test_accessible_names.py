"""Every button, frame and radio of the Train page has a name that says what it does and to
which run (ui.icon_buttons, the frames' titles), as chromium's accessibility tree reads it: the
run table's icon buttons were all "pause icon", "stop icon", "delete icon", and both chart
frames "ui.live_figures.live_figures".

Streamlit's own parts of a select box (its "Open", "Clear all" and each chip's "Remove x") are
named within their labelled box and are not Train-page controls of ours: they may repeat."""

from __future__ import annotations

import re
from collections import Counter

from playwright.sync_api import Page, expect

from harness.browser import settled
from harness.server import Server

WAIT_MS = 30_000
ROLES = {"button", "Iframe", "radiogroup", "radio"}
IN_A_SELECT_BOX = "function () { return !!this.closest('[data-testid=stMultiSelect], [data-testid=stSelectbox]'); }"
RUNS = ("Q-learning", "Soft Q-learning β=1")  # the form's default pair


def named_controls(page: Page) -> list[tuple[str, str]]:
    """(role, accessible name) of every control of ROLES on the page, outside select boxes."""
    cdp = page.context.new_cdp_session(page)
    cdp.send("DOM.getDocument", {"depth": 0})
    found = []
    for node in cdp.send("Accessibility.getFullAXTree")["nodes"]:
        role = node.get("role", {}).get("value")
        if node.get("ignored") or role not in ROLES or "backendDOMNodeId" not in node:
            continue
        obj = cdp.send("DOM.resolveNode", {"backendNodeId": node["backendDOMNodeId"]})["object"]
        inside = cdp.send(
            "Runtime.callFunctionOn", {"objectId": obj["objectId"], "functionDeclaration": IN_A_SELECT_BOX}
        )
        if not inside["result"]["value"]:
            found.append((role, node.get("name", {}).get("value", "")))
    cdp.detach()
    return found


def test_every_control_of_the_train_page_is_named_by_run_and_purpose(server: Server, page: Page) -> None:
    page.goto(server.url)
    page.locator(".st-key-start button").click()
    first, second = RUNS
    page.get_by_role("button", name=f"Pause run {first}", exact=True).click(timeout=WAIT_MS)
    page.get_by_role("button", name=f"Stop run {second}", exact=True).click(timeout=WAIT_MS)
    expect(page.get_by_role("button", name=f"Resume run {first}", exact=True)).to_be_visible(timeout=WAIT_MS)
    expect(page.get_by_role("button", name=f"Continue run {second}", exact=True)).to_be_visible(timeout=WAIT_MS)
    settled(page)

    controls = named_controls(page)
    assert [c for c in controls if not c[1].strip()] == [], "a control without a name"
    repeated = [c for c, n in Counter(controls).items() if n > 1]
    assert repeated == [], "names that do not say which run or what for"
    names = {name for _, name in controls}
    for run in RUNS:
        assert {f"Stop run {run}", f"Remove run {run}", f"Share run {run}"} <= names
    assert {("Iframe", "Live runs and learning curves"), ("Iframe", "Pictures: V(s) and π(a|s) arrows")} <= set(
        controls
    )
    assert {("radiogroup", "Picture"), ("radiogroup", "Colour scale")} <= set(controls)

    icon = page.get_by_role("button", name=f"Stop run {first}", exact=True).bounding_box()
    assert icon["width"] < 2 * icon["height"]  # still an icon: the name is not drawn

    curves = page.frame_locator("iframe[title='Live runs and learning curves']")
    for chart in ("Return curve", "Episode length curve", "Policy entropy curve"):
        expect(curves.get_by_role("figure", name=chart, exact=True)).to_be_visible(timeout=WAIT_MS)
    pictures = page.frame_locator("iframe[title^='Pictures']")
    for run in RUNS:
        picture = re.compile(rf"^V\(s\) and π\(a\|s\) arrows of {re.escape(run)} · episode \d+$")
        expect(pictures.get_by_role("figure", name=picture)).to_be_visible(timeout=WAIT_MS)
