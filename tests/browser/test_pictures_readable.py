"""Every grid picture readable in chromium, on a desktop (1400 px) and a phone (390 px): a cell
is at least 40 px and square, or the picture scrolls sideways to its last column; no number,
title or label runs into another or under an arrow (read from the SVG plotly drew, with
picture_geometry). Pictures also follow their options, mark edited cells, and show a run's
label as text, never as markup."""

from __future__ import annotations

import re
from urllib.parse import urlsplit

from picture_geometry import GEOMETRY, problems
from playwright.sync_api import Page, expect

from harness.browser import choose, live
from rlinf.store.runstore import RunStore

expect.set_options(timeout=20_000)  # a loaded 2-core machine redraws slowly
PHONE, DESKTOP = {"width": 390, "height": 844}, {"width": 1400, "height": 1000}

ALL_DOCS = (
    "() => [document, ...[...document.querySelectorAll('iframe')].flatMap(f => {"
    " try { return f.contentDocument ? [f.contentDocument] : []; } catch (e) { return []; } })]"
)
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


def wait_for_pictures(page: Page, n: int) -> None:
    """Until ``n`` grid pictures are drawn (a loaded machine redraws slowly after a resize)."""
    page.wait_for_function(f"() => ({ALL_DOCS})().flatMap(d => ({GEOMETRY})(d)).length >= {n}", timeout=60_000)
    page.wait_for_timeout(1000)


def no_exception(page: Page) -> None:
    assert page.locator("[data-testid='stException']").count() == 0


def test_the_solvers_three_grids_are_readable_on_a_desktop_and_scroll_on_a_phone(shared_server, page: Page):
    page.set_viewport_size(DESKTOP)
    page.goto(f"{shared_server.url}/dp_steps")
    page.get_by_role("button", name="Jump to convergence").click()
    expect(page.get_by_text(re.compile(r"converged at sweep \d+"))).to_have_count(3)
    wait_for_pictures(page, 3)
    grids = pictures(page)
    assert len(grids) == 3 and problems(grids) == [], problems(grids)
    assert not any(g["clipped"] for g in grids)  # at 1400 px each grid shows whole
    assert min(g["cell"] for g in grids) >= 55 and len(grids[0]["texts"]) > 40  # every cell's value written
    page.set_viewport_size(PHONE)
    page.wait_for_timeout(1500)
    wait_for_pictures(page, 3)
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


DRAWN = {  # a JS test on a trace of the picture kind each mode draws
    MODES[0]: "t.name === 'π(a|s)' || (t.type === 'heatmap' && t.colorbar && t.colorbar.title.text === 'V (↑ better)')",
    MODES[1]: "t.fill === 'toself'",
    MODES[2]: "t.type === 'heatmap' && t.colorbar && t.colorbar.title.text === 'log10(1+n)'",
}


def show_mode(page: Page, mode: str) -> None:
    """Pick a picture mode and wait until its pictures are drawn (a loaded machine redraws slowly)."""
    page.get_by_text(mode, exact=True).click()
    page.wait_for_function(
        f"""() => ({ALL_DOCS})().flatMap(d => [...d.querySelectorAll('.js-plotly-plot')])
          .filter(el => el._fullData && el._fullData.some(t => {DRAWN[mode]})).length >= 1""",
        timeout=60_000,
    )
    page.wait_for_timeout(1500)  # the other runs' pictures in the same frame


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


PAYLOAD = '<a href="http://evil.invalid/x">Click for the results</a> <span style="font-size:60px;color:red">HUGE</span>'
MARKUP = f"""() => ({ALL_DOCS})().map(d => [
    d.querySelectorAll('a[href*="evil.invalid"]').length,
    [...d.querySelectorAll('*')].filter(e => e.style && e.style.fontSize === '60px').length,
    [...d.querySelectorAll('.gtitle, .legendtext, .textpoint text')]
      .filter(t => t.textContent.includes('<a href')).length,
  ])"""
"""Per document: links and 60 px spans made from the label (must be none), and plotly texts that
show the label's markup as text (must be some: the label did reach the pictures)."""


def edited_pictures(page: Page) -> list[str]:
    """Titles of the grid pictures that outline an edited cell."""
    return page.evaluate(
        f"""() => ({ALL_DOCS})().flatMap(d => [...d.querySelectorAll('.js-plotly-plot')]
          .filter(el => el._fullData && el._fullData.some(t => t.name === 'edited'))
          .map(el => (el._fullLayout.title && el._fullLayout.title.text) || '(untitled)'))"""
    )


def open_section(page: Page, title: str, drawn: str | None = None) -> None:
    """Open an expander of the Train page; ``drawn``: the key of a picture box it then shows."""
    page.get_by_text(title, exact=True).click()
    if drawn:
        expect(page.locator(f".st-key-picture-{drawn} .main-svg").first).to_be_visible(timeout=30_000)
    page.wait_for_timeout(1500)


def rename_in_library(context, server, train: Page, run_id: str, label: str) -> None:
    """The run library's Rename, in another tab of the same browser (which controls the run)."""
    library = context.new_page()
    library.goto(f"{server.url}/library?{urlsplit(train.url).query}")
    library.get_by_role("combobox", name="Selected runs").fill(run_id)
    library.get_by_role("option", name=re.compile(rf"· {re.escape(run_id)}$")).click()
    library.keyboard.press("Escape")
    library.get_by_text("Rename", exact=True).first.click()  # the expander
    library.get_by_label("Label", exact=True).fill(label)
    library.get_by_role("button", name="Rename", exact=True).click()
    expect(library.get_by_text(re.compile(f"Renamed .* to '{re.escape(label)}'"))).to_be_visible()
    library.close()


def no_markup(page: Page) -> int:
    """Asserts no element was made from the label; returns how many plotly texts show it as text."""
    found = page.evaluate(MARKUP)
    assert all(links == 0 and huge == 0 for links, huge, _ in found), found
    return sum(shown for _, _, shown in found)


def test_an_edit_is_marked_in_every_picture_and_a_label_is_never_markup(server, browser):
    context = browser.new_context(viewport=DESKTOP)
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.goto(server.url)
    box = page.get_by_label("Episodes", exact=True)
    box.fill("100000")
    box.press("Enter")
    expect(box).to_have_value("100000")
    page.wait_for_timeout(1500)  # the rerun that takes the value
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).locator(".run-line")).to_have_count(2, timeout=60_000)
    # a reward edit: the message says the reward it set, every picture of that world outlines the cell
    open_section(page, "Edit the world while it learns")
    choose(page, page.get_by_label("Make it"), "reward")
    page.get_by_role("button", name="Apply edit").click()
    expect(page.get_by_text(re.compile(r"Cell \(2, 6\) becomes reward −10 on entering"))).to_be_visible()
    page.wait_for_function(
        f"() => ({ALL_DOCS})().some(d => [...d.querySelectorAll('.js-plotly-plot')]"
        ".some(el => el._fullData && el._fullData.some(t => t.name === 'edited')))",
        timeout=30_000,
    )
    assert len(edited_pictures(page)) == 1  # the V picture of the edited run, not the other run's
    open_section(page, "Watch the agent", "watch-fig")
    open_section(page, "Check against the exact solution", "exact-exact")
    titles = edited_pictures(page)
    assert len(titles) == 4 and {"learned (mean Q over seeds)", "exact (hard)"} <= set(titles), titles
    # the watch picture's title whole and clear of any toolbar, wrapped to the picture's width
    watch = page.locator(".st-key-picture-watch-fig")
    assert watch.locator(".modebar").count() == 0
    svg, title = watch.locator(".main-svg").first.bounding_box(), watch.locator(".gtitle").bounding_box()
    assert svg["x"] <= title["x"] and title["x"] + title["width"] <= svg["x"] + svg["width"], (svg, title)
    assert title["y"] >= svg["y"]

    # a label full of markup, on a grid run and on a Taxi run (a table picture)
    with RunStore(server.db) as store:
        cliff = next(r.run_id for r in store.list_runs() if r.algo == "q")
    rename_in_library(context, server, page, cliff, PAYLOAD)
    expect(live(page).locator(".run-line .name").first).to_contain_text(PAYLOAD, timeout=15_000)
    page.wait_for_timeout(3000)  # the rename reaches the page's rerun and the pictures' next refresh
    shown = {}
    for mode in (*MODES[1:], MODES[0]):
        show_mode(page, mode)
        page.wait_for_timeout(3000)
        shown[mode] = no_markup(page)
    assert min(shown.values()) >= 1, shown  # V, Q and visits wrote the label out as text
    page.reload()  # a full page run: the watch picture's title takes the new label
    if not page.locator(".st-key-picture-watch-fig").count():
        open_section(page, "Watch the agent", "watch-fig")
    expect(page.locator(".st-key-picture-watch-fig .gtitle")).to_contain_text(PAYLOAD, timeout=30_000)
    no_markup(page)
    env = page.get_by_label("Environment")
    choose(page, env, "Taxi-v4")
    expect(env).to_have_value("Taxi-v4")
    page.wait_for_timeout(1500)  # the rerun that takes the choice
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).locator(".run-line")).to_have_count(4)
    with RunStore(server.db) as store:
        taxi = next(r.run_id for r in store.list_runs() if r.env.startswith("Taxi") and r.algo == "q")
    rename_in_library(context, server, page, taxi, PAYLOAD + " taxi")
    taxi_titles = f"""() => ({ALL_DOCS})().flatMap(d => [...d.querySelectorAll('.js-plotly-plot .gtitle')]
          .map(t => t.textContent).filter(t => t.includes(' taxi')))"""
    page.wait_for_function(f"() => ({taxi_titles})().length > 0", timeout=60_000)
    found = page.evaluate(taxi_titles)
    assert all(t.startswith("<a href") for t in found), found  # the table's title, as typed
    no_markup(page)
    no_exception(page)
    context.close()
