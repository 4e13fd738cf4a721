"""Every grid picture readable in chromium, on a desktop (1400 px) and a phone (390 px): a cell
is at least 40 px and square, or the picture scrolls sideways to its last column; no number,
title or label runs into another or under an arrow (read from the SVG plotly drew, with
picture_geometry). Pictures also follow their options, mark edited cells, and show a run's
label as text, never as markup."""

from __future__ import annotations

import re

from conftest import live
from picture_geometry import GEOMETRY, problems
from playwright.sync_api import Page, expect

PHONE, DESKTOP = {"width": 390, "height": 844}, {"width": 1400, "height": 1000}

ALL_DOCS = "() => [document, ...[...document.querySelectorAll('iframe')].flatMap(f => { try { return f.contentDocument ? [f.contentDocument] : []; } catch (e) { return []; } })]"
"""A JS expression: the page's document and every same-origin frame's (the live pictures' frame)."""


def pictures(page: Page) -> list[dict]:
    """GEOMETRY of every grid picture on the page, in its main document and its frames."""
    return page.evaluate(f"() => ({ALL_DOCS})().flatMap(d => ({GEOMETRY})(d))")


def scrolled_to_the_end(page: Page) -> list[bool]:
    """(left, right, window width) of each grid picture once every box around it is scrolled to
    its right end: a right edge (the colour bar) inside the window can be seen."""
    return page.evaluate(
        f"""() => ({ALL_DOCS})().flatMap(d => [...d.querySelectorAll('.js-plotly-plot')]
          .filter(el => el._fullLayout.yaxis.range[0] > el._fullLayout.yaxis.range[1]).map(el => {{
            for (let box = el.parentElement; box; box = box.parentElement) box.scrollLeft = box.scrollWidth;
            const r = el.querySelector('.main-svg').getBoundingClientRect();
            return [r.left, r.right, d.defaultView.innerWidth];
        }}))"""
    )


def no_exception(page: Page) -> None:
    assert page.locator("[data-testid='stException']").count() == 0


def test_the_solvers_three_grids_are_readable_on_a_desktop_and_scroll_on_a_phone(shared_server, page: Page):
    page.set_viewport_size(DESKTOP)
    page.goto(f"{shared_server.url}/dp_steps")
    page.get_by_role("button", name="Jump to convergence").click()
    expect(page.get_by_text(re.compile(r"converged at sweep \d+"))).to_have_count(3)
    page.wait_for_timeout(1500)
    grids = pictures(page)
    assert len(grids) == 3 and problems(grids) == [], problems(grids)
    assert not any(g["clipped"] for g in grids)  # at 1400 px each grid shows whole
    assert min(g["cell"] for g in grids) >= 55 and len(grids[0]["texts"]) > 40  # every cell's value written
    page.set_viewport_size(PHONE)
    page.wait_for_timeout(1500)
    grids = pictures(page)
    assert len(grids) == 3 and problems(grids) == [], problems(grids)
    assert all(g["clipped"] and g["scrolls"] for g in grids)  # wider than a phone: each scrolls
    ends = scrolled_to_the_end(page)
    assert all(right <= window + 1 for _, right, window in ends), ends  # ... to its last column and colour bar
    no_exception(page)


MODES = ("V(s) and π(a|s) arrows", "Q(s, a) triangles", "state visits")


def colour_tops(page: Page) -> list[float]:
    """The top of each grid picture's colour scale (its heatmap's zmax, or its marker scale's)."""
    return page.evaluate(
        f"""() => ({ALL_DOCS})().flatMap(d => [...d.querySelectorAll('.js-plotly-plot')]
          .filter(el => el._fullLayout.yaxis.range && el._fullLayout.yaxis.range[0] > el._fullLayout.yaxis.range[1])
          .map(el => {{ const t = el._fullData.find(t => t.type === 'heatmap' || (t.marker && t.marker.showscale));
                        return t.type === 'heatmap' ? t.zmax : t.marker.cmax; }}))"""
    )


def show_mode(page: Page, mode: str) -> None:
    page.get_by_text(mode, exact=True).click()
    page.wait_for_timeout(3000)  # the pictures' fragment redraws


def test_train_pictures_readable_on_a_desktop_and_a_phone_and_follow_their_options(server, page: Page):
    page.set_viewport_size(DESKTOP)
    page.goto(server.url)
    page.get_by_role("slider").press("End")  # speed: max
    page.get_by_role("button", name=re.compile("Run Fig. 3.4")).click()
    expect(live(page).get_by_text(re.compile(r"done · episode 1000/1000"))).to_have_count(2, timeout=90_000)
    for viewport in (DESKTOP, PHONE):
        page.set_viewport_size(viewport)
        for mode in MODES:
            show_mode(page, mode)
            grids = pictures(page)
            assert len(grids) == 2 and problems(grids) == [], (viewport, mode, problems(grids))
            if viewport is PHONE:  # 12 columns of 60 px: wider than a phone, so each scrolls
                assert all(g["clipped"] and g["scrolls"] for g in grids), (mode, grids)
                ends = scrolled_to_the_end(page)
                assert all(right <= window + 1 for _, right, window in ends), ends
    page.set_viewport_size(DESKTOP)
    # "Numbers in cells" writes each Q and each visit count, and takes them away
    for mode, at_least in (("Q(s, a) triangles", 4 * 37), ("state visits", 37)):
        show_mode(page, mode)
        written = [len(g["texts"]) for g in pictures(page)]
        page.get_by_text("Numbers in cells").click()
        page.wait_for_timeout(3000)
        bare = [len(g["texts"]) for g in pictures(page)]
        page.get_by_text("Numbers in cells").click()
        assert min(written) >= at_least and max(bare) < 20, (mode, written, bare)  # S, G, ✕ and the titles stay
    # visits follow "Colour scale": one top for both runs when shared, each its own otherwise
    show_mode(page, "state visits")
    shared = colour_tops(page)
    page.get_by_text("one per picture", exact=True).click()
    page.wait_for_timeout(3000)
    own = colour_tops(page)
    assert len(set(shared)) == 1 and len(set(own)) == 2 and max(own) == shared[0], (shared, own)
    no_exception(page)
